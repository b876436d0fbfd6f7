#pragma once

// What the pipeline acquires from (DESIGN.md Sec. 6, "one strand owns the hardware"): the
// simulated robot (SimHardware) or the real devices (DeviceHardware). Either owns one
// thread on which every acquisition runs to completion before the next, so two
// acquisitions never interleave however many jobs ask at once.

#include <chrono>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "core/scan/calibration.hpp"
#include "core/scan/raw_scan.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/devices/device_error.hpp"

namespace patrol::daemon {

class SimHardware;

/// A robot pose (odometry, or in simulation the world pose the robot is driven to),
/// metres and radians.
struct RobotPose {
  double x_m = 0.0;
  double y_m = 0.0;
  double yaw_rad = 0.0;
};

/// What one acquisition returns: the raw scan and what it cost.
struct Acquired {
  RawScan raw;
  std::string variant;       ///< simulation: the world it was taken in
  double wall_s = 0.0;       ///< wall time of the acquisition itself
  double queued_s = 0.0;     ///< wall time spent waiting for the hardware thread
  double simulated_s = 0.0;  ///< simulation: the stop's duration on the simulated clock
  /// When the hardware thread started and ended it (two acquisitions never overlap).
  std::chrono::steady_clock::time_point started, ended;
  /// The camera failed during the stop: the images taken before (usually none) are
  /// kept, the rest were skipped, and the scan is spatial only (AcquisitionReport).
  std::optional<DeviceError> camera_failure;
};

/// A device became unavailable or came back, as the hardware itself noticed it (a call
/// on the device failed or succeeded, or an idle probe / reconnection while nothing
/// acquired). Delivered on the hardware thread.
struct HardwareHealthEvent {
  bool fault = true;              ///< false: recovered
  std::string device;             ///< role: "laser", "pan-tilt", "camera"
  std::string model;              ///< e.g. "SICK LMS 200"
  std::string port;               ///< serial device path or camera source
  std::string kind;               ///< fault: timeout, disconnected, protocol, fault
  std::string message;            ///< fault: the DeviceError's text; recovered: "back after 3.2 s"
  double down_for_s = 0.0;        ///< recovered: seconds since the fault
  double detected_after_s = 0.0;  ///< fault: seconds since the device last answered
};
using HardwareListener = std::function<void(const HardwareHealthEvent&)>;

class Hardware {
 public:
  virtual ~Hardware() = default;

  /// Drives to / records `pose` and acquires one stop on the hardware thread.
  /// `progress(what, done, total)` is called from that thread. Throws DeviceError when
  /// the laser or the pan-tilt fails; a failing camera only ends the images
  /// (Acquired::camera_failure).
  virtual Acquired acquire(const std::optional<RobotPose>& pose,
                           const AcquisitionProgress& progress = {}) = 0;
  virtual const Calibration& calibration() const = 0;
  /// "simulated" or "devices", for /status.
  virtual std::string kind() const = 0;

  /// True when the hardware watches its devices itself and reports every change through
  /// the listener; false when the pipeline infers health from acquisition errors (the
  /// simulation).
  virtual bool tracks_health() const { return false; }
  /// The listener of health changes (tracks_health() only); replacing it waits for a
  /// call in progress, so after set_health_listener({}) it is never called again.
  // NOLINTNEXTLINE(performance-unnecessary-value-param): overrides move it into place
  virtual void set_health_listener(HardwareListener /*listener*/) {}
  /// Devices for /status: [{name, model, port, available, error, ...}] (tracks_health()).
  virtual nlohmann::json devices() const { return nlohmann::json::array(); }
  /// Devices that are unavailable now: role -> the error (tracks_health()).
  virtual std::map<std::string, std::string> unavailable() const { return {}; }

  /// The simulated robot, or nullptr on real hardware.
  virtual SimHardware* sim() { return nullptr; }
};

}  // namespace patrol::daemon
