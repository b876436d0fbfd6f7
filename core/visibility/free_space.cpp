#include "core/visibility/free_space.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>

namespace patrol {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
// Kept per query for min_scans (validate bounds it).
constexpr std::size_t kMaxScans = 8;
// Kept per query for veto_returns.
constexpr std::size_t kMaxVeto = 4;

}  // namespace

void validate(const FreeSpaceParams& p) {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("free-space parameters: " + what);
  };
  if (!(p.pixel_deg >= 0.01 && p.pixel_deg <= 10.0)) fail("pixel_deg outside 0.01..10");
  if (!(p.min_reach_deg >= 0.0) || !(p.min_reach_m >= 0.0)) fail("negative reach");
  if (!(p.max_reach_deg > 0.0 && p.max_reach_deg <= 45.0)) fail("max_reach_deg outside (0, 45]");
  if (!(p.margin_m >= 0.0 && p.margin_m <= 1.0)) fail("margin_m outside 0..1 m");
  if (!(p.min_range_m >= 0.0)) fail("min_range_m negative");
  if (p.min_scans < 1 || p.min_scans > kMaxScans) fail("min_scans outside 1..8");
  if (p.veto_returns < 1 || p.veto_returns > kMaxVeto) fail("veto_returns outside 1..4");
}

FreeSpace::FreeSpace(const FreeSpaceParams& params)
    : params_(params), pixel_rad_(params.pixel_deg * kDeg) {
  validate(params_);
  cols_ = static_cast<int>(std::lround(360.0 / params_.pixel_deg));
}

std::size_t FreeSpace::memory_bytes() const {
  std::size_t bytes = images_.capacity() * sizeof(Image);
  for (const Image& im : images_) bytes += im.range_mm.capacity() * sizeof(std::uint16_t);
  return bytes;
}

void FreeSpace::insert_scan(const Eigen::Vector3f& origin,
                            std::span<const Eigen::Vector3f> returns) {
  const double col_rad = 2.0 * std::numbers::pi / cols_;
  const int all_rows = static_cast<int>(std::ceil(std::numbers::pi / pixel_rad_));
  struct Pixel {
    int row, col;
    std::uint16_t mm;
  };
  std::vector<Pixel> pixels;
  pixels.reserve(returns.size());
  int lo = all_rows;
  int hi = -1;
  for (const Eigen::Vector3f& q : returns) {
    const Eigen::Vector3d v = (q - origin).cast<double>();
    const double r = v.norm();
    if (!std::isfinite(r) || r < params_.min_range_m) continue;
    const double el = std::asin(std::clamp(v.z() / r, -1.0, 1.0));
    const int row =
        std::clamp(static_cast<int>((el + 0.5 * std::numbers::pi) / pixel_rad_), 0, all_rows - 1);
    const int col = std::clamp(
        static_cast<int>((std::atan2(v.y(), v.x()) + std::numbers::pi) / col_rad), 0, cols_ - 1);
    // Millimetres rounded down and clamped: both only lower the stored range.
    const auto mm = static_cast<std::uint16_t>(std::clamp(std::floor(r * 1000.0), 1.0, 65535.0));
    pixels.push_back({row, col, mm});
    lo = std::min(lo, row);
    hi = std::max(hi, row);
  }
  Image im;
  im.origin = origin;
  if (hi >= lo) {
    im.row0 = lo;
    im.rows = hi - lo + 1;
    im.range_mm.assign(static_cast<std::size_t>(im.rows) * static_cast<std::size_t>(cols_), 0);
    for (const Pixel& px : pixels) {
      std::uint16_t& cell = im.range_mm[static_cast<std::size_t>((px.row - lo) * cols_ + px.col)];
      if (cell == 0 || px.mm < cell) cell = px.mm;
      im.max_mm = std::max(im.max_mm, px.mm);
    }
  }
  images_.push_back(std::move(im));
}

float FreeSpace::scan_excess(const Image& im, const Eigen::Vector3f& p) const {
  if (im.rows == 0) return -1.0F;
  const Eigen::Vector3d v = (p - im.origin).cast<double>();
  const double r = v.norm();
  if (!std::isfinite(r) || r < params_.min_range_m) return -1.0F;
  // A pixel at or nearer than this ends the search: the reference saw something there.
  const double limit_mm = (r + params_.margin_m) * 1000.0;
  if (limit_mm >= im.max_mm) return -1.0F;  // nothing seen beyond p
  const double reach = std::max(params_.min_reach_deg * kDeg, params_.min_reach_m / r);
  if (reach > params_.max_reach_deg * kDeg) return -1.0F;
  const double sin_el = std::clamp(v.z() / r, -1.0, 1.0);
  const double el = std::asin(sin_el);
  const int hr = static_cast<int>(std::ceil(reach / pixel_rad_));
  const int row = static_cast<int>((el + 0.5 * std::numbers::pi) / pixel_rad_) - im.row0;
  if (row + hr < 0 || row - hr >= im.rows) return -1.0F;
  const double col_rad = 2.0 * std::numbers::pi / cols_;
  // An azimuth pixel spans less angle away from the horizon: cos(|el| + reach), floored.
  const double cos_el = std::sqrt(std::max(0.0, 1.0 - sin_el * sin_el));
  const double c = std::max(cos_el * std::cos(reach) - std::abs(sin_el) * std::sin(reach), 0.01);
  const int ha = std::min(static_cast<int>(std::ceil(reach / (col_rad * c))), (cols_ - 1) / 2);
  const int col = std::clamp(
      static_cast<int>((std::atan2(v.y(), v.x()) + std::numbers::pi) / col_rad), 0, cols_ - 1);
  // The central window: within min_reach_deg of p's direction, where the scan's lines
  // and beams on both sides of p lie.
  const double central_rad = params_.min_reach_deg * kDeg;
  const int hrc = static_cast<int>(std::ceil(central_rad / pixel_rad_));
  const int hac = static_cast<int>(std::ceil(central_rad / (col_rad * c)));
  const double occluder_mm = (r - params_.margin_m) * 1000.0;
  const std::size_t veto = params_.veto_returns;
  std::size_t near = 0;
  bool central_pass = false;
  // The veto_returns smallest ranges not in front of p, ascending.
  std::array<std::uint16_t, kMaxVeto> smallest{};
  smallest.fill(UINT16_MAX);
  for (int rr = std::max(0, row - hr); rr <= std::min(im.rows - 1, row + hr); ++rr) {
    const std::uint16_t* line = im.range_mm.data() + static_cast<std::ptrdiff_t>(rr) * cols_;
    const bool central_row = std::abs(rr - row) <= hrc;
    for (int cc = col - ha; cc <= col + ha; ++cc) {
      const std::uint16_t mm = line[cc < 0 ? cc + cols_ : cc >= cols_ ? cc - cols_ : cc];
      if (mm == 0) continue;  // no return: no evidence either way
      const bool central = central_row && std::abs(cc - col) <= hac;
      if (mm < occluder_mm) {
        // A surface in front of p: next to p's direction, p may lie in its shadow or on
        // it (a floor seen at a grazing angle between two lines); farther out, it only
        // hides what lies behind it.
        if (central) return -1.0F;
        continue;
      }
      if (mm <= limit_mm && ++near >= veto) return -1.0F;  // a surface at p
      central_pass = central_pass || (central && mm > limit_mm);
      std::size_t i = veto - 1;
      if (mm >= smallest[i]) continue;
      smallest[i] = mm;
      for (; i > 0 && smallest[i] < smallest[i - 1]; --i) std::swap(smallest[i], smallest[i - 1]);
    }
  }
  if (!central_pass || smallest[veto - 1] == UINT16_MAX) return -1.0F;
  return static_cast<float>(smallest[veto - 1] * 0.001 - r - params_.margin_m);
}

std::vector<std::size_t> FreeSpace::nearest_scans(const Eigen::Vector3f& origin,
                                                  std::size_t k) const {
  std::vector<std::size_t> order(images_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const auto d2 = [&](std::size_t i) { return (images_[i].origin - origin).squaredNorm(); };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return d2(a) < d2(b); });
  if (order.size() > k) order.resize(k);
  return order;
}

float FreeSpace::excess(const Eigen::Vector3f& p, std::span<const std::size_t> scans) const {
  // The min_scans largest excesses, descending.
  std::array<float, kMaxScans> top{};
  const std::size_t k = params_.min_scans;
  std::size_t found = 0;
  const std::size_t n = scans.empty() ? images_.size() : scans.size();
  for (std::size_t j = 0; j < n; ++j) {
    const float e = scan_excess(images_[scans.empty() ? j : scans[j]], p);
    if (!(e > 0.0F)) continue;
    std::size_t i = std::min(found, k - 1);
    if (found >= k && e <= top[k - 1]) continue;
    top[i] = e;
    for (; i > 0 && top[i] > top[i - 1]; --i) std::swap(top[i], top[i - 1]);
    found = std::min(found + 1, k);
  }
  return found >= k ? top[k - 1] : 0.0F;
}

}  // namespace patrol
