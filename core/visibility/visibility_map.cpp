#include "core/visibility/visibility_map.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/visibility/voxel_traversal.hpp"

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;
using ndt_detail::pack;

// A Fibonacci sphere: kDirectionBins nearly evenly spread unit vectors.
const std::array<Eigen::Vector3f, kDirectionBins>& bin_centres() {
  static const std::array<Eigen::Vector3f, kDirectionBins> centres = [] {
    std::array<Eigen::Vector3f, kDirectionBins> c{};
    const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < kDirectionBins; ++i) {
      const double z = 1.0 - (2.0 * i + 1.0) / kDirectionBins;
      const double r = std::sqrt(1.0 - z * z);
      const double phi = golden * i;
      c[static_cast<std::size_t>(i)] =
          Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z).cast<float>();
    }
    return c;
  }();
  return centres;
}

void add_saturating(std::uint16_t& v) {
  if (v < std::numeric_limits<std::uint16_t>::max()) ++v;
}

SpaceState classify(const VoxelCounts& c, const VisibilityParams& p) {
  const std::uint32_t seen = std::uint32_t{c.passes} + c.hits;
  if (seen < p.min_observations || seen == 0) return SpaceState::kUnseen;
  if (c.hits >= p.occupied_min_hits && c.hits >= p.occupied_min_fraction * seen) {
    return SpaceState::kOccupied;
  }
  return SpaceState::kFree;
}

}  // namespace

int direction_bin(const Eigen::Vector3f& d) {
  const auto& c = bin_centres();
  int best = 0;
  float best_dot = -2.0F;
  for (int k = 0; k < kDirectionBins; ++k) {
    const float dot = c[static_cast<std::size_t>(k)].dot(d);
    if (dot > best_dot) {
      best_dot = dot;
      best = k;
    }
  }
  return best;
}

Eigen::Vector3f direction_bin_centre(int k) {
  return bin_centres().at(static_cast<std::size_t>(k));
}

std::uint32_t direction_bins_within(const Eigen::Vector3f& d, double angle_rad) {
  const auto min_dot = static_cast<float>(std::cos(angle_rad));
  const auto& c = bin_centres();
  std::uint32_t mask = 0;
  for (int k = 0; k < kDirectionBins; ++k) {
    if (c[static_cast<std::size_t>(k)].dot(d) >= min_dot) mask |= std::uint32_t{1} << k;
  }
  // The nearest bin always counts, even for an angle below the bin spacing.
  return mask | (std::uint32_t{1} << direction_bin(d));
}

Eigen::Vector3f direction_bins_mean(std::uint32_t bins) {
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  int n = 0;
  for (int k = 0; k < kDirectionBins; ++k) {
    if ((bins >> k & 1U) != 0) {
      sum += bin_centres()[static_cast<std::size_t>(k)];
      ++n;
    }
  }
  return n > 0 ? Eigen::Vector3f(sum / static_cast<float>(n)) : sum;
}

void validate(const VisibilityParams& p) {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("visibility parameters: " + what);
  };
  if (!(p.voxel_size >= 0.005 && p.voxel_size <= 10.0)) fail("voxel_size outside 0.005..10 m");
  if (!(p.max_range_m > 0.0 && p.max_range_m <= 1000.0)) fail("max_range_m outside (0, 1000] m");
  if (!(p.ray_dedupe_m >= 0.0 && p.ray_dedupe_m <= p.voxel_size)) {
    fail("ray_dedupe_m outside 0..voxel_size");
  }
  if (!(p.occupied_min_fraction >= 0.0 && p.occupied_min_fraction <= 1.0)) {
    fail("occupied_min_fraction outside 0..1");
  }
}

VisibilityMap::VisibilityMap(const VisibilityParams& params)
    : params_(params), inv_voxel_size_(1.0 / params.voxel_size) {
  validate(params_);
}

std::optional<CellIndex> VisibilityMap::voxel_of(const Eigen::Vector3f& p) const {
  return ndt_detail::cell_of(p, static_cast<float>(inv_voxel_size_));
}

Eigen::Vector3f VisibilityMap::centre_of(const CellIndex& v) const {
  const Eigen::Vector3d c(v.x + 0.5, v.y + 0.5, v.z + 0.5);
  return (c * params_.voxel_size).cast<float>();
}

VoxelCounts VisibilityMap::counts(const CellIndex& voxel) const {
  if (!ndt_detail::in_key_range(voxel)) return {};
  const VoxelCounts* c = voxels_.find(pack(voxel));
  return c == nullptr ? VoxelCounts{} : *c;
}

SpaceState VisibilityMap::state(const CellIndex& voxel) const {
  return classify(counts(voxel), params_);
}

SpaceState VisibilityMap::state(const Eigen::Vector3f& p) const {
  const std::optional<CellIndex> v = voxel_of(p);
  return v ? state(*v) : SpaceState::kUnseen;
}

std::vector<VisibilityMap::Ray> VisibilityMap::dedupe(std::span<const Eigen::Vector3f> returns,
                                                      std::size_t& skipped) const {
  std::vector<Ray> rays;
  skipped = 0;
  if (params_.ray_dedupe_m <= 0.0) {
    rays.reserve(returns.size());
    for (const Eigen::Vector3f& p : returns) {
      if (p.allFinite()) {
        rays.push_back({p, 1});
      } else {
        ++skipped;
      }
    }
    return rays;
  }
  // Centroid per dedupe cell, accumulated in double (a cell may merge thousands).
  std::vector<Eigen::Vector3d> sums;
  FlatCellMap<std::uint32_t> index(returns.size() / 8 + 16);
  const auto inv = static_cast<float>(1.0 / params_.ray_dedupe_m);
  bool inserted = false;
  for (const Eigen::Vector3f& p : returns) {
    const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv);
    if (!c) {
      ++skipped;
      continue;
    }
    const std::uint32_t i =
        index.find_or_insert(pack(*c), static_cast<std::uint32_t>(rays.size()), inserted);
    if (inserted) {
      rays.push_back({p, 0});
      sums.emplace_back(Eigen::Vector3d::Zero());
    }
    sums[i] += p.cast<double>();
    ++rays[i].returns;
  }
  for (std::size_t i = 0; i < rays.size(); ++i) {
    rays[i].end = (sums[i] / rays[i].returns).cast<float>();
  }
  return rays;
}

VisibilityInsertStats VisibilityMap::insert_scan(const Eigen::Vector3f& origin,
                                                 std::span<const Eigen::Vector3f> returns) {
  VisibilityInsertStats stats;
  stats.returns = returns.size();
  if (!origin.allFinite()) {
    stats.skipped_invalid = returns.size();
    return stats;
  }
  const std::vector<Ray> rays = dedupe(returns, stats.skipped_invalid);
  const Eigen::Vector3d o = origin.cast<double>();
  bool inserted = false;
  for (const Ray& ray : rays) {
    Eigen::Vector3d e = ray.end.cast<double>();
    const double length = (e - o).norm();
    if (length < 1e-6) {
      ++stats.skipped_invalid;
      continue;
    }
    const Eigen::Vector3d dir = (e - o) / length;
    const bool clipped = length > params_.max_range_m;
    if (clipped) {
      e = o + dir * params_.max_range_m;
      ++stats.clipped;
    }
    const std::optional<CellIndex> hit = voxel_of(ray.end);
    const std::size_t visits =
        traverse_voxels(o, e, inv_voxel_size_, [&](const CellIndex& c, double, double) {
          if (!clipped && hit && c == *hit) return true;  // the last voxel: a hit, below
          add_saturating(voxels_.find_or_insert(pack(c), VoxelCounts{}, inserted).passes);
          return true;
        });
    if (visits == 0) {
      ++stats.skipped_invalid;
      continue;
    }
    stats.voxel_visits += visits;
    ++stats.rays;
    if (!clipped && hit) {
      VoxelCounts& v = voxels_.find_or_insert(pack(*hit), VoxelCounts{}, inserted);
      add_saturating(v.hits);
      v.hit_directions |= std::uint32_t{1} << direction_bin(dir.cast<float>());
    }
  }
  ++scans_;
  rays_ += stats.rays;
  return stats;
}

bool VisibilityMap::line_of_sight(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                                  double end_clearance_m) const {
  const Eigen::Vector3d ad = a.cast<double>();
  const Eigen::Vector3d bd = b.cast<double>();
  const double length = (bd - ad).norm();
  if (!(length > end_clearance_m)) return true;
  const double t_limit = 1.0 - end_clearance_m / length;
  bool clear = true;
  traverse_voxels(ad, bd, inv_voxel_size_, [&](const CellIndex& c, double t_enter, double) {
    if (t_enter > t_limit) return false;
    if (state(c) == SpaceState::kOccupied) {
      clear = false;
      return false;
    }
    return true;
  });
  return clear;
}

DisappearedResult VisibilityMap::disappeared(const Eigen::Vector3f& origin,
                                             std::span<const Eigen::Vector3f> returns,
                                             const DisappearedParams& q,
                                             const PassFilter& filter) const {
  DisappearedResult out;
  if (!origin.allFinite()) return out;
  std::size_t skipped = 0;
  const std::vector<Ray> rays = dedupe(returns, skipped);
  const Eigen::Vector3d o = origin.cast<double>();
  FlatCellMap<std::uint32_t> index;
  bool inserted = false;
  for (const Ray& ray : rays) {
    Eigen::Vector3d e = ray.end.cast<double>();
    const double length = (e - o).norm();
    if (length < 1e-6) continue;
    const Eigen::Vector3d dir = (e - o) / length;
    double t_limit = 1.0 - q.end_clearance_m / length;
    if (length > params_.max_range_m) {
      e = o + dir * params_.max_range_m;
      t_limit = 1.0;
    }
    if (t_limit <= 0.0) continue;
    ++out.rays;
    const std::uint32_t similar = direction_bins_within(dir.cast<float>(), q.similar_direction_rad);
    traverse_voxels(o, e, inv_voxel_size_, [&](const CellIndex& c, double t_enter, double t_exit) {
      // Voxels from here on end too close to the return to count.
      if (t_exit > t_limit) return false;
      const VoxelCounts* v = voxels_.find(pack(c));
      if (v == nullptr || classify(*v, params_) != SpaceState::kOccupied) return true;
      ++out.candidate_passes;
      if ((v->hit_directions & similar) == 0) {
        ++out.rejected_direction;
        return true;
      }
      if (filter && !filter(RayPass{origin, ray.end, c, static_cast<float>(t_enter),
                                    static_cast<float>(t_exit)})) {
        ++out.rejected_by_caller;
        return true;
      }
      const std::uint32_t i =
          index.find_or_insert(pack(c), static_cast<std::uint32_t>(out.voxels.size()), inserted);
      if (inserted) out.voxels.push_back(PassedVoxel{c, 0, 0, *v});
      ++out.voxels[i].passes;
      return true;
    });
  }
  // Current returns ending in the voxels found: a surface still (partly) there.
  for (const Eigen::Vector3f& p : returns) {
    const std::optional<CellIndex> c = voxel_of(p);
    if (!c) continue;
    std::uint32_t* i = index.find(pack(*c));
    if (i != nullptr) ++out.voxels[*i].current_hits;
  }
  std::sort(out.voxels.begin(), out.voxels.end(), [](const PassedVoxel& a, const PassedVoxel& b) {
    return pack(a.voxel) < pack(b.voxel);
  });
  return out;
}

std::vector<std::pair<CellIndex, VoxelCounts>> VisibilityMap::voxels() const {
  std::vector<std::pair<std::uint64_t, VoxelCounts>> keyed;
  keyed.reserve(voxels_.size());
  voxels_.for_each([&](std::uint64_t key, const VoxelCounts& c) { keyed.emplace_back(key, c); });
  std::sort(keyed.begin(), keyed.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<std::pair<CellIndex, VoxelCounts>> out;
  out.reserve(keyed.size());
  for (const auto& [key, c] : keyed) out.emplace_back(ndt_detail::unpack(key), c);
  return out;
}

}  // namespace patrol
