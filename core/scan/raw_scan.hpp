#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/transform.hpp"

namespace patrol {

/// Why a laser beam carries no range. The codes cover the SICK LMS 200's special
/// distance values (issue 8) so a real driver loses no information.
enum class NoReturn : std::uint8_t {
  kNone = 0,       ///< the beam has a valid range
  kMaxRange = 1,   ///< nothing within the measuring range (LMS 8183 / 8189, or a window)
  kDazzled = 2,    ///< LMS 8190
  kLowSignal = 3,  ///< LMS 8187: too little light came back
  kInvalid = 4,    ///< LMS 8191
  kReadError = 5,  ///< LMS 8186
};
inline constexpr std::uint8_t kNoReturnLast = 5;  ///< largest valid NoReturn value

/// One line of a 2D laser scanner, as the device delivers it.
///
/// Laser frame: x along the central beam, y to its left, z up out of the scan plane;
/// beam i points along (cos a, sin a, 0) with a = first_angle_deg + i * step_deg
/// (counter-clockwise about +z). An LMS 200 angle b (0..180, 90 = centre) is a = b - 90.
struct LaserLine {
  double stamp_s = 0.0;                 ///< when the line was measured (its middle beam), seconds
  double first_angle_deg = 0.0;         ///< angle of beam 0, degrees
  double step_deg = 0.0;                ///< angle between neighbouring beams, degrees (> 0)
  std::vector<std::uint16_t> range_mm;  ///< per beam, millimetres; 0 where there is no return
  std::vector<NoReturn> no_return;      ///< per beam; kNone exactly where range_mm is valid
  /// Ground truth in simulation: per beam the id of the object hit (-1: nothing).
  /// Empty for real devices.
  std::vector<std::int32_t> object_id;

  std::size_t size() const { return range_mm.size(); }
  double angle_deg(std::size_t i) const {
    return first_angle_deg + step_deg * static_cast<double>(i);
  }
  /// True when the per-beam arrays agree in length and reasons agree with ranges.
  bool valid() const;
};

/// The pan-tilt unit's measured position at one instant.
struct PanTiltSample {
  double stamp_s = 0.0;   ///< seconds, same clock as the laser lines
  double pan_deg = 0.0;   ///< + turns left (counter-clockwise seen from above)
  double tilt_deg = 0.0;  ///< + looks down, - looks up (paper Sec. VI-B: -40 up, +30 down)
};

/// One tilting sweep of the laser at a fixed pan (paper Sec. VI-B).
struct RawSweep {
  double pan_deg = 0.0;                ///< commanded pan
  double tilt_from_deg = 0.0;          ///< commanded start tilt
  double tilt_to_deg = 0.0;            ///< commanded end tilt
  std::vector<LaserLine> lines;        ///< in time order
  std::vector<PanTiltSample> pantilt;  ///< in time order, bracketing the lines
};

/// One camera image of a stop with the pan-tilt position it was taken at.
struct RawImage {
  cv::Mat bgr;            ///< CV_8UC3
  double stamp_s = 0.0;   ///< capture time, seconds
  PanTiltSample pantilt;  ///< measured pan-tilt position at capture
};

/// One RGB-D frame (e.g. a TUM RGB-D or Kinect recording): the scan kind without laser.
struct RgbdFrame {
  cv::Mat bgr;                        ///< CV_8UC3
  cv::Mat depth;                      ///< CV_16UC1, aligned to bgr pixel for pixel; 0 = no reading
  double depth_units_per_m = 1000.0;  ///< raw depth value of 1 m (TUM: 5000, Kinect mm: 1000)
  PinholeCamera camera;               ///< intrinsics of both images
  Transform T_robot_camera = Transform::Identity();  ///< camera (optical frame) in robot frame
  double stamp_s = 0.0;
};

/// Everything recorded at one stop, before any processing: the input of `colourise`.
/// Either laser sweeps + images (the paper's rig) or one RGB-D frame.
struct RawScan {
  std::string id;
  double stamp_s = 0.0;                            ///< start of the stop's acquisition, seconds
  Transform T_odom_robot = Transform::Identity();  ///< odometry at the stop
  std::optional<Transform> T_world_robot_true;     ///< ground truth, where known
  std::vector<RawSweep> sweeps;
  std::vector<RawImage> images;
  std::optional<RgbdFrame> rgbd;
};

/// The pan-tilt position at time t, linearly interpolated between the two samples
/// around it (the pan-tilt moves continuously during a sweep, so a line's tilt must come
/// from the measured positions, not from the command). nullopt when t lies outside the
/// samples' time span by more than `extrapolate_s` (within that margin the nearest
/// sample is used), or when the two samples around t are more than `max_gap_s` apart
/// (the unit stopped answering, so its motion in between is unknown). Samples must be in
/// time order.
std::optional<PanTiltSample> interpolate_pantilt(std::span<const PanTiltSample> samples, double t_s,
                                                 double extrapolate_s = 0.0,
                                                 double max_gap_s = 1e9);

}  // namespace patrol
