#pragma once

// Where the reference tour returned points, at the sensor's resolution (beyond the paper,
// DESIGN.md Sec. 3 "Visibility"). The NDT summarises a 0.5 m cell by Gaussians whose
// support reaches past the real edge of a board or a corner, and the visibility map's
// voxels are 10 cm; neither says whether a current ray that passes an edge went through
// the surface or just past it. This set of small cells holding reference returns does:
// a pass through a surface is confirmed only where the reference really had returns all
// around the crossing (ChangeDetector::confirm_pass).

#include <Eigen/Core>
#include <cstddef>
#include <span>

#include "core/ndt/cell_map.hpp"

namespace patrol {

/// A sparse set of cubic cells, each holding at least one reference return.
class SurfaceSamples {
 public:
  /// `cell_m`: the cell edge, metres. 0.02 m is the voxel the model keeps each reference
  /// scan's cloud at (ModelSettings::scan_cloud_voxel_m) and about the laser's point
  /// spacing at 4 m (0.25 deg); a finer cell would leave holes in a sampled surface.
  /// Throws std::invalid_argument outside 0.001..1 m.
  explicit SurfaceSamples(double cell_m = 0.02);

  double cell_m() const { return cell_m_; }
  std::size_t cell_count() const { return cells_.size(); }
  /// Heap bytes.
  std::size_t memory_bytes() const { return cells_.memory_bytes(); }

  /// Adds returns (model frame); non-finite or out-of-range points are skipped.
  void insert(std::span<const Eigen::Vector3f> points);
  /// True when the cell holding `p` holds a reference return.
  bool occupied(const Eigen::Vector3f& p) const;

 private:
  double cell_m_;
  float inv_cell_;
  ndt_detail::FlatCellMap<std::uint8_t> cells_;
};

}  // namespace patrol
