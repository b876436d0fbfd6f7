#pragma once

#include <string>

#include "core/scan/raw_scan.hpp"

namespace patrol {

/// Fixed properties of a 2D laser scanner in its current configuration.
struct LaserScannerInfo {
  std::string model;             ///< e.g. "SICK LMS 200"
  double first_angle_deg = 0.0;  ///< angle of beam 0 in the laser frame (see LaserLine)
  double step_deg = 0.0;         ///< angular resolution
  int beams = 0;                 ///< beams per line
  double line_rate_hz = 0.0;     ///< complete lines per second
  double max_range_m = 0.0;      ///< farthest range reported
};

/// A 2D laser scanner streaming lines (e.g. a SICK LMS 200 in continuous output mode).
///
/// Lines are stamped on the clock the scanner was given (the driver stamps on arrival),
/// so that the acquisition can pair them with pan-tilt positions on the same clock.
/// All calls throw DeviceError on device failures.
class LaserScanner {
 public:
  virtual ~LaserScanner() = default;
  virtual LaserScannerInfo info() const = 0;
  /// Starts streaming; lines measured before this call are never returned.
  virtual void start() = 0;
  /// Stops streaming and drops buffered lines.
  virtual void stop() = 0;
  /// The oldest line measured since start() that was not returned yet; waits up to
  /// `timeout_s` for one (DeviceError kTimeout after that).
  virtual LaserLine read_line(double timeout_s) = 0;
};

}  // namespace patrol
