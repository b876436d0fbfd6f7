#pragma once

#include <cstddef>
#include <vector>

#include "core/scan/calibration.hpp"
#include "core/scan/raw_scan.hpp"
#include "core/scan/scan.hpp"

namespace patrol {

/// Parameters of turning a raw stop into a coloured scan (paper Sec. VI-B, Fig. 6).
struct ColouriseParams {
  /// Returns closer than this are dropped (the robot's own body, dust on the window), m.
  double min_range_m = 0.05;
  /// A line whose two neighbouring pan-tilt samples are further apart than this gets no
  /// tilt (the unit stopped reporting, its motion in between is unknown) and is dropped, s.
  double max_pantilt_gap_s = 0.5;
  /// Occlusion test: the laser depths projected into an image are kept in a z-buffer of
  /// cells this many pixels wide. Laser points land about 5 px apart across and 10-15 px
  /// apart along the tilt in a 1280 x 960 image, so a cell plus its neighbours
  /// (`zbuffer_radius_cells`) always holds some laser point on every surface seen.
  int zbuffer_cell_px = 8;
  /// The nearest depth of a point's cell is taken over this many cells around it.
  int zbuffer_radius_cells = 1;
  /// A point farther from the camera than the nearest laser depth around its pixel by
  /// more than `occlusion_tolerance_m + occlusion_tolerance_rel * depth` is hidden from
  /// the camera (parallax between laser and camera) and stays uncoloured. The relative
  /// part covers the depth spread of a z-buffer neighbourhood on surfaces seen at a
  /// grazing angle (the floor a few metres away).
  double occlusion_tolerance_m = 0.10;
  double occlusion_tolerance_rel = 0.05;
  /// Laser-shadow test: behind every laser return lies space the laser never saw. The
  /// camera, off the laser by the baseline b (calibration), sees that space as a band
  /// leaving the return's pixel away from the laser's side, b f (1 / d_return - 1 / d)
  /// pixels long at depth d. A point whose camera ray crosses such a band nearer than the
  /// point by more than the occlusion tolerance is seen through unseen space (a shelf
  /// board's top between the laser's and the camera's heights, the laser's ray passing
  /// under it), so its colour there is not confirmed and the next image is tried. The
  /// z-buffer above cannot see this: the board's nearest return can lie more than a
  /// neighbourhood away (measured 9-36 px on reading_room). Off: the z-buffer test alone.
  bool laser_shadow = true;
  /// How far across the band a return's shadow reaches on either side of its pixel:
  /// the laser's rays pass between samples too, so a return stands for the gap to its
  /// neighbours. 4 px is the widest gap between two beams of one line (0.25 deg at
  /// f = 914 px, the default camera), the spacing across a band when the camera is above
  /// or below the laser, as on the default rig.
  double shadow_half_width_px = 4.0;
  /// When the image whose centre a point projects nearest to cannot see it, try the next
  /// nearest image that can (true), or leave the point uncoloured (false).
  bool try_other_images = true;
  /// RGB-D scans: every how many pixels (in u and v) a point is made.
  int rgbd_stride_px = 2;
  /// RGB-D scans: depths beyond this are dropped (noise grows with depth squared), m.
  double rgbd_max_depth_m = 8.0;
};

/// What colourising did, so a caller can tell a good scan from a poor one.
struct ColouriseStats {
  std::size_t lines = 0;                      ///< laser lines in the raw scan
  std::size_t lines_without_tilt = 0;         ///< lines dropped: no pan-tilt position around them
  std::size_t returns = 0;                    ///< beams with a range
  std::size_t points = 0;                     ///< points in the scan
  std::size_t coloured = 0;                   ///< points with a colour
  std::size_t occluded = 0;                   ///< in some image, but hidden from the camera in all
  std::size_t laser_shadow_refused = 0;       ///< an image refused by the laser-shadow test alone
  std::size_t outside_images = 0;             ///< in no image at all
  std::vector<std::size_t> points_per_sweep;  ///< laser points made from each sweep
};

struct ColouriseResult {
  Scan scan;
  ColouriseStats stats;
};

/// The coloured scan of one stop: every laser return becomes a point in the robot frame
/// (each line placed by the pan-tilt position interpolated at its time stamp); each point
/// is coloured from the image whose centre it projects nearest to, by bilinear sampling,
/// unless the camera cannot see it there (parallax occlusion test against the laser
/// depths projected into that image). Points outside every image keep their geometry,
/// uncoloured. In simulation the field "object_id" holds each point's ground-truth object
/// (-1: unknown). An RGB-D frame becomes points from its depth, coloured by its own pixel.
ColouriseResult colourise_scan(const RawScan& raw, const Calibration& calib,
                               const ColouriseParams& params = {});

/// colourise_scan without the statistics.
Scan colourise(const RawScan& raw, const Calibration& calib, const ColouriseParams& params = {});

/// The name of the per-point ground-truth object id field.
inline constexpr const char* kObjectIdField = "object_id";

}  // namespace patrol
