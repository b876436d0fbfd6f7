#pragma once

#include "core/scan/raw_scan.hpp"

namespace patrol {

/// The travel and speed limits of a pan-tilt unit, degrees and degrees per second.
struct PanTiltLimits {
  double pan_min_deg = -180.0;
  double pan_max_deg = 180.0;
  double tilt_min_deg = -90.0;  ///< most upward
  double tilt_max_deg = 90.0;   ///< most downward
  double max_pan_speed_deg_s = 60.0;
  double max_tilt_speed_deg_s = 60.0;
};

/// A pan-tilt unit with absolute positioning (e.g. a FLIR/DP PTU or an Amtec PowerCube).
/// Angles follow PanTiltSample: pan + left, tilt + down. All calls throw DeviceError
/// on device failures; commands outside the limits throw std::invalid_argument.
class PanTilt {
 public:
  virtual ~PanTilt() = default;
  virtual PanTiltLimits limits() const = 0;
  /// Speeds for the following moves (clamped to the limits by the device).
  virtual void set_speed(double pan_deg_s, double tilt_deg_s) = 0;
  /// Starts a move to the absolute position and returns at once (non-blocking).
  virtual void move_to(double pan_deg, double tilt_deg) = 0;
  /// Blocks until the last move has finished; DeviceError kTimeout after `timeout_s`.
  virtual void wait(double timeout_s) = 0;
  /// Blocking move: move_to then wait.
  void move_to_and_wait(double pan_deg, double tilt_deg, double timeout_s) {
    move_to(pan_deg, tilt_deg);
    wait(timeout_s);
  }
  /// The measured position, stamped with the middle of the query (a serial query takes
  /// tens of milliseconds, during which the unit keeps moving).
  virtual PanTiltSample position() = 0;
  /// True while a move is in progress.
  virtual bool moving() = 0;
  /// Stops at once where the unit is.
  virtual void halt() = 0;
};

}  // namespace patrol
