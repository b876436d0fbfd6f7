#pragma once

// Multi-pose fusion of a patrol (beyond the paper, DESIGN.md Sec. 3): the regions every
// pose found, merged in the model frame; a region one pose saw while other poses that
// looked at the same place saw nothing there is transient (a person walking by).

#include <cstddef>
#include <span>
#include <vector>

#include "core/detection/change_detector.hpp"

namespace patrol {

struct FusionParams {
  /// Regions are compared by the cells of this edge their members occupy, metres.
  double cell_m = 0.1;
  /// Regions of one kind whose cells touch (26-neighbourhood) or overlap are merged.
  bool merge_touching = true;
  /// A pose without a region there still saw the change when at least this many of its
  /// ray ends of the region's kind (appeared, colour) lie in the region's cells, or of
  /// its rays pass through them (disappeared).
  std::size_t min_confirming_rays = 3;
  /// A pose contradicts a region when it saw at least this share of the region's cells
  /// the other way: passed through them (appeared: nothing there), or ended in them with
  /// unchanged points (colour, disappeared: the old surface still there) ...
  double min_contradicted_cells = 0.5;
  /// ... and at least this many cells.
  std::size_t min_contradicting_cells = 2;
  /// A region seen by one pose is transient when at least this many poses contradict it.
  std::size_t min_contradicting_poses = 1;
  /// Member points kept per merged region.
  std::size_t max_region_points = 4000;
};

struct FusionStats {
  std::size_t input_regions = 0;
  std::size_t regions = 0;         ///< after merging
  std::size_t transient = 0;       ///< of those
  std::size_t confirmations = 0;   ///< (region, pose) pairs added to seen_by by rays
  std::size_t contradictions = 0;  ///< (region, pose) pairs in contradicted_by
};

struct FusionResult {
  std::vector<ChangeRegion> regions;  ///< ordered by kind, then by first pose and position
  FusionStats stats;
};

/// Merges the regions of `scans` (one patrol, all in the model frame). Each merged region
/// lists in seen_by the poses that reported or confirmed it, in contradicted_by those
/// whose rays saw the place unchanged, and is transient when one pose saw it and at
/// least min_contradicting_poses contradict it. Its evidence crops are those of its
/// largest member.
FusionResult fuse_detections(std::span<const ScanDetection> scans, const FusionParams& params = {});

}  // namespace patrol
