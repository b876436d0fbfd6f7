#pragma once

// Voxel traversal of a line segment (Amanatides & Woo, "A Fast Voxel Traversal Algorithm
// for Ray Tracing", Eurographics 1987): the voxels a ray passes through, in order, with
// one comparison and one addition per voxel.

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "core/ndt/cell_map.hpp"

namespace patrol {

/// Visits the voxels (cubes of edge 1 / inv_voxel_size, voxel (x, y, z) covering
/// [x s, (x+1) s) and so on) that the segment a -> b passes through, from a's voxel to
/// b's, calling f(const CellIndex& voxel, double t_enter, double t_exit) where t is the
/// fraction of the segment (0 at a, 1 at b). f returns false to stop early. Returns the
/// number of voxels visited. A segment with a non-finite end, or one reaching beyond the
/// +-2^20-voxel key range, visits nothing.
///
/// Where the segment passes exactly through a voxel edge or corner, the order in which
/// the touching voxels are stepped into is the one rounding gives; every step moves
/// towards b's voxel, so the last voxel visited is always b's.
template <typename F>
std::size_t traverse_voxels(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                            double inv_voxel_size, F&& f) {
  const Eigen::Vector3d sa = a * inv_voxel_size;
  const Eigen::Vector3d sb = b * inv_voxel_size;
  constexpr double kLimit = ndt_detail::kCellLimit - 1;
  // Also false for NaN.
  if (!(sa.cwiseAbs().maxCoeff() < kLimit && sb.cwiseAbs().maxCoeff() < kLimit)) return 0;

  // Indexed by axis (plain arrays: an int axis index needs no conversion).
  std::int32_t cell[3] = {};
  std::int32_t end[3] = {};
  std::int32_t step[3] = {};
  double t_max[3] = {};
  double t_delta[3] = {};
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::size_t remaining = 0;
  for (int k = 0; k < 3; ++k) {
    const double fa = std::floor(sa[k]);
    cell[k] = static_cast<std::int32_t>(fa);
    end[k] = static_cast<std::int32_t>(std::floor(sb[k]));
    const double d = sb[k] - sa[k];
    // t at which the segment crosses the next voxel boundary along axis k, and the t
    // between two crossings (Amanatides & Woo's tMax and tDelta).
    if (d > 0.0) {
      step[k] = 1;
      t_max[k] = (fa + 1.0 - sa[k]) / d;
      t_delta[k] = 1.0 / d;
    } else if (d < 0.0) {
      step[k] = -1;
      t_max[k] = (sa[k] - fa) / -d;
      t_delta[k] = -1.0 / d;
    } else {
      t_max[k] = kInf;
      t_delta[k] = kInf;
    }
    remaining += static_cast<std::size_t>(std::abs(end[k] - cell[k]));
  }

  double t = 0.0;
  for (std::size_t visited = 1;; ++visited) {
    // The next crossing among the axes that have not reached b's voxel yet (rounding
    // can put a crossing of a finished axis first).
    int k = -1;
    for (int j = 0; j < 3; ++j) {
      if (cell[j] != end[j] && (k < 0 || t_max[j] < t_max[k])) k = j;
    }
    const double t_exit = k < 0 ? 1.0 : std::min(t_max[k], 1.0);
    if (!f(CellIndex{cell[0], cell[1], cell[2]}, t, t_exit) || k < 0 || remaining == 0) {
      return visited;
    }
    t = t_exit;
    cell[k] += step[k];
    t_max[k] += t_delta[k];
    --remaining;
  }
}

}  // namespace patrol
