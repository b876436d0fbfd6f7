#include "core/cloud/point_cloud.hpp"

#include <algorithm>
#include <cassert>
#include <stdexcept>
#include <utility>

namespace patrol {

void PointCloud::push_back(const Eigen::Vector3f& p) {
  assert(!has_colour() && fields.empty());
  positions.push_back(p);
}

void PointCloud::push_back(const Eigen::Vector3f& p, Rgb c, bool valid) {
  assert(colours.size() == positions.size() && fields.empty());
  positions.push_back(p);
  colours.push_back(c);
  colour_valid.push_back(valid ? 1 : 0);
}

void PointCloud::reserve(std::size_t n) {
  positions.reserve(n);
  if (has_colour()) {
    colours.reserve(n);
    colour_valid.reserve(n);
  }
  for (auto& f : fields) f.values.reserve(n);
}

const ScalarField* PointCloud::field(std::string_view name) const {
  auto it = std::find_if(fields.begin(), fields.end(),
                         [&](const ScalarField& f) { return f.name == name; });
  return it == fields.end() ? nullptr : &*it;
}

ScalarField* PointCloud::field(std::string_view name) {
  return const_cast<ScalarField*>(std::as_const(*this).field(name));
}

ScalarField& PointCloud::add_field(std::string_view name, float initial) {
  if (ScalarField* existing = field(name)) return *existing;
  fields.push_back({std::string(name), std::vector<float>(size(), initial)});
  return fields.back();
}

bool PointCloud::valid() const {
  const std::size_t n = size();
  if (!colours.empty() && colours.size() != n) return false;
  if (colour_valid.size() != colours.size()) return false;
  return std::all_of(fields.begin(), fields.end(),
                     [n](const ScalarField& f) { return f.values.size() == n; });
}

PointCloud PointCloud::select(std::span<const std::size_t> indices) const {
  PointCloud out;
  out.positions.reserve(indices.size());
  for (std::size_t i : indices) out.positions.push_back(positions[i]);
  if (has_colour()) {
    out.colours.reserve(indices.size());
    out.colour_valid.reserve(indices.size());
    for (std::size_t i : indices) {
      out.colours.push_back(colours[i]);
      out.colour_valid.push_back(colour_valid[i]);
    }
  }
  for (const auto& f : fields) {
    ScalarField g{f.name, {}};
    g.values.reserve(indices.size());
    for (std::size_t i : indices) g.values.push_back(f.values[i]);
    out.fields.push_back(std::move(g));
  }
  return out;
}

void PointCloud::append(const PointCloud& other) {
  if (other.empty()) return;
  if (empty() && !has_colour() && fields.empty()) {
    *this = other;
    return;
  }
  if (has_colour() != other.has_colour() || fields.size() != other.fields.size()) {
    throw std::invalid_argument("PointCloud::append: the clouds carry different attributes");
  }
  positions.insert(positions.end(), other.positions.begin(), other.positions.end());
  colours.insert(colours.end(), other.colours.begin(), other.colours.end());
  colour_valid.insert(colour_valid.end(), other.colour_valid.begin(), other.colour_valid.end());
  for (auto& f : fields) {
    const ScalarField* g = other.field(f.name);
    if (g == nullptr) {
      throw std::invalid_argument("PointCloud::append: the other cloud has no field '" + f.name +
                                  "'");
    }
    f.values.insert(f.values.end(), g->values.begin(), g->values.end());
  }
}

}  // namespace patrol
