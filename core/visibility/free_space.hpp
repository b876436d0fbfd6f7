#pragma once

// Free space seen by the reference scans' own rays, at the laser's angular resolution
// (beyond the paper, DESIGN.md Sec. 3 "Visibility"). The NDT explains a point by any
// Gaussian whose support covers it, and a Gaussian that mixes two surfaces (a floor and
// wall corner, a rail and the wall above a door) covers space between them that the
// reference saw empty; the visibility map knows free space at 0.1 m only. A reference
// scan that measured, in the direction of a point from its sensor, a range clearly
// beyond the point saw that point's place free: a point there now is new. This is the
// free-space violation test of ray-based change detection (spherical range images, e.g.
// Underwood et al., ICRA 2013).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace patrol {

/// How the range images are made and asked. Defaults come from the SICK LMS 200 of the
/// paper (0.25 deg along a line, tilt lines 0.53 deg apart at 10 deg/s, range noise
/// sigma 1 cm), the model's 2 cm voxelised scan clouds (ModelSettings::scan_cloud_voxel_m)
/// and the registration error of the evaluation (docs/evaluation.md).
struct FreeSpaceParams {
  /// Pixel edge of a range image, degrees: the laser's step along a line. Tilt lines are
  /// 0.53 deg apart, so a far surface fills about every second row; the query's
  /// neighbourhood bridges the gaps.
  double pixel_deg = 0.25;
  /// A query looks at the pixels around the point's direction. Within this angle of it
  /// (the central window), degrees, a return nearer than the point less margin_m vetoes:
  /// the point may lie in its shadow, or on a surface seen at a grazing angle between
  /// two lines (a floor whose next line lands 0.3 m beyond). 0.6 deg is more than the 0.53
  /// deg between tilt lines, so the window holds a line on each side of the point.
  double min_reach_deg = 0.6;
  /// The whole neighbourhood reaches at least min_reach_deg and this far across the ray
  /// at the point's range, metres. There, veto_returns returns within margin_m of the
  /// point's range veto (a surface at the point: an edge the current point lies on, a
  /// board's face), nearer returns outside the central window are ignored (they hide
  /// what lies behind them, not the point: the floor in front of a door's foot), and the
  /// evidence is the veto_returns-th nearest of the rest. 3 cm: neighbouring returns of
  /// the 2 cm voxelised cloud lie up to a voxel's diagonal across the ray apart (2.8 cm),
  /// more than 0.6 deg nearer than 2.7 m.
  double min_reach_m = 0.03;
  /// A neighbourhood wider than this (a point very near a reference sensor) gives no
  /// evidence, degrees: it would cost many pixels for a place the reference saw from
  /// a few decimetres.
  double max_reach_deg = 4.0;
  /// A range within this of the point's (along the ray) is a surface at the point;
  /// beyond it, the reference saw past the point, metres: 1 cm of registration error in
  /// the model frame (paper_lab's worst) plus one sigma of the laser's range noise (1 cm)
  /// on the current point. The veto needs veto_returns such ranges and the evidence is
  /// the veto_returns-th nearest range beyond, which adds about two sigmas of the
  /// reference's own noise: a point on an unchanged surface shows evidence after a ~4
  /// sigma excursion towards the sensor. A worse pose of one reference scan is held off
  /// by min_scans. Checked on every evaluation run (docs/evaluation.md, "Free space of
  /// the reference rays"): 4 cm leaves paper_lab's door (5-6.5 cm in front of the wall)
  /// all but unchanged.
  double margin_m = 0.02;
  /// Returns within margin_m of the point's range in its neighbourhood that veto the
  /// evidence. 2: one noisy return of the surface just behind the point does not (a wall
  /// 5 cm behind a door has a 3-sigma return towards it in about one neighbourhood of
  /// ten: they hold 30-100 returns), a surface at the point shows several (beams are
  /// 0.25 deg apart along a line).
  std::size_t veto_returns = 2;
  /// Returns nearer their sensor than this are dropped (the robot itself), metres.
  double min_range_m = 0.1;
  /// Evidence needs this many reference scans that saw past the point: one scan with a
  /// poor pose (a tour's drift, e.g. 5.6 cm over reading_room's) cannot create it.
  std::size_t min_scans = 2;
};

/// Throws std::invalid_argument naming the first parameter that makes no sense.
void validate(const FreeSpaceParams& params);

/// Per reference scan, a spherical range image around its sensor origin (model-frame
/// directions), each pixel the minimum range of the returns in it.
class FreeSpace {
 public:
  explicit FreeSpace(const FreeSpaceParams& params = {});

  const FreeSpaceParams& params() const { return params_; }
  std::size_t scan_count() const { return images_.size(); }
  /// Heap bytes.
  std::size_t memory_bytes() const;

  /// Adds one reference scan: its sensor origin and returns, model frame. Non-finite
  /// returns and those nearer than min_range_m are skipped.
  void insert_scan(const Eigen::Vector3f& origin, std::span<const Eigen::Vector3f> returns);

  /// How far the reference saw past `p` (model frame) beyond the margin, metres: the
  /// min_scans-th largest, over `scans` (indices in insertion order; empty: all), of one
  /// scan's evidence (FreeSpaceParams: the veto_returns-th nearest range in p's
  /// neighbourhood that is not in front of p, less |p - origin| and margin_m, when
  /// nothing vetoes and the central window holds such a range beyond the margin). 0: no
  /// evidence.
  float excess(const Eigen::Vector3f& p, std::span<const std::size_t> scans = {}) const;

  /// The indices of the `k` scans whose sensor origins lie nearest `origin` (all when
  /// there are no more), nearest first.
  std::vector<std::size_t> nearest_scans(const Eigen::Vector3f& origin, std::size_t k) const;

 private:
  struct Image {
    Eigen::Vector3f origin;
    int row0 = 0;  // elevation row of the first stored row
    int rows = 0;
    std::uint16_t max_mm = 0;             // the farthest return
    std::vector<std::uint16_t> range_mm;  // rows x cols_, 0: no return
  };
  // The excess of one scan, or a negative value when it gives no evidence.
  float scan_excess(const Image& image, const Eigen::Vector3f& p) const;

  FreeSpaceParams params_;
  double pixel_rad_;
  int cols_;  // azimuth pixels over 360 deg
  std::vector<Image> images_;
};

}  // namespace patrol
