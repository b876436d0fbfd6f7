#include "core/visibility/surface_samples.hpp"

#include <stdexcept>

namespace patrol {

SurfaceSamples::SurfaceSamples(double cell_m)
    : cell_m_(cell_m), inv_cell_(static_cast<float>(1.0 / cell_m)) {
  if (!(cell_m >= 0.001 && cell_m <= 1.0)) {
    throw std::invalid_argument("surface samples: cell_m outside 0.001..1 m");
  }
}

void SurfaceSamples::insert(std::span<const Eigen::Vector3f> points) {
  bool inserted = false;
  for (const Eigen::Vector3f& p : points) {
    const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv_cell_);
    if (c && ndt_detail::in_key_range(*c)) cells_.find_or_insert(ndt_detail::pack(*c), 1, inserted);
  }
}

bool SurfaceSamples::occupied(const Eigen::Vector3f& p) const {
  const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv_cell_);
  return c && ndt_detail::in_key_range(*c) && cells_.find(ndt_detail::pack(*c)) != nullptr;
}

}  // namespace patrol
