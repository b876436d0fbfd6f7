#pragma once

#include <functional>
#include <optional>
#include <string_view>
#include <vector>

#include "core/scan/raw_scan.hpp"
#include "hardware/devices/camera.hpp"
#include "hardware/devices/clock.hpp"
#include "hardware/devices/device_error.hpp"
#include "hardware/devices/laser_scanner.hpp"
#include "hardware/devices/odometry.hpp"
#include "hardware/devices/pan_tilt.hpp"

namespace patrol {

/// How one stop is recorded. Defaults are the paper's (Sec. VI-B) where it gives them.
struct AcquisitionParams {
  /// Pan of each laser sweep, degrees relative to the robot's heading.
  std::vector<double> sweep_pans_deg = {-60.0, 0.0, 60.0};
  double tilt_from_deg = -40.0;  ///< sweep start tilt (looking up), degrees
  double tilt_to_deg = 30.0;     ///< sweep end tilt (looking down), degrees
  /// Tilt speed during a sweep, degrees/s. Not in the paper: 10 deg/s with an LMS 200 at
  /// 0.25 deg (18.75 lines/s) gives a line every 0.53 deg and ~130 lines per sweep, about
  /// 50 000 points ("tens of thousands" per sweep, paper Fig. 6).
  double sweep_tilt_speed_deg_s = 10.0;
  /// Pan of each image, degrees relative to the robot's heading.
  std::vector<double> image_pans_deg = {-90.0, -60.0, -30.0, 0.0, 30.0, 60.0, 90.0};
  double image_tilt_deg = -5.0;  ///< tilt of every image (looking slightly up), degrees
  /// Speed of the positioning moves between sweeps and images, degrees/s.
  double move_speed_deg_s = 60.0;
  /// Wait after a positioning move before an image, so the head has stopped shaking, s.
  double settle_s = 0.2;
  /// During a sweep the pan-tilt position is read after a line whenever the last reading
  /// is at least this old, s (0: after every line).
  double pantilt_poll_period_s = 0.0;
  /// A sweep is complete once the tilt is within this of its goal, degrees.
  double arrival_tolerance_deg = 0.05;
  double line_timeout_s = 1.0;    ///< longest wait for one laser line, s
  double camera_timeout_s = 2.0;  ///< longest wait for one image, s
  /// A move may take this much longer than its distance at the unit's speed, s
  /// (acceleration, query overhead).
  double move_timeout_margin_s = 5.0;
  /// A camera failure ends the stop's images instead of failing the stop: the scan is
  /// kept, spatial only, and the failure is reported (AcquisitionReport). The daemon sets
  /// it: detection without the camera falls back to the spatial test.
  bool images_optional = false;
};

/// What acquire_stop reports besides the scan.
struct AcquisitionReport {
  /// With images_optional: the camera's failure at the first image it did not deliver;
  /// that image and the later ones were skipped.
  std::optional<DeviceError> camera_failure;
};

/// The devices of one rig, all stamping on `clock`.
struct AcquisitionDevices {
  LaserScanner& laser;
  PanTilt& pantilt;
  Camera& camera;
  OdometrySource& odometry;
  Clock& clock;
};

/// Called after each sweep and image: (what was just done, steps done, steps in total).
using AcquisitionProgress = std::function<void(std::string_view, int, int)>;

/// Records one stop as in the paper's Sec. VI-B: one tilting laser sweep per sweep pan,
/// with the pan-tilt position read continuously so each line's tilt can be interpolated
/// later (the unit may move slower or less evenly than commanded), then one image per
/// image pan. Throws DeviceError when a device fails and leaves the laser stopped.
/// The result has no id and no ground truth: the caller adds them.
RawScan acquire_stop(const AcquisitionDevices& devices, const AcquisitionParams& params = {},
                     const AcquisitionProgress& progress = {}, AcquisitionReport* report = nullptr);

}  // namespace patrol
