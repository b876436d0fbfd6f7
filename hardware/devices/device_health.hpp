#pragma once

// The health of one device as the daemon's hardware strand sees it: every call on the
// device ends in success or a DeviceError, and this turns that stream into the two
// transitions an operator cares about, "device failed" (the daemon's hardware.fault
// event) and "device back". Pure: no clock of its own (the caller passes the time), no
// threads, no logging.
//
// How the strand uses it, with the drivers of hardware/drivers:
//   try { line = laser.read_line(t); if (auto e = health.succeeded(now)) publish(*e); }
//   catch (const DeviceError& err) { if (auto e = health.failed(err, now)) publish(*e); }
// and, while a device is down and nothing else calls it, once per poll period:
//   if (driver.ensure_connected()) { if (auto e = health.succeeded(now)) publish(*e); }
// (Lms200Driver::ensure_connected, PtuDriver::ensure_connected reopen with backoff, so
// polling often costs nothing.) A disconnection or a device fault is a failure at once;
// timeouts and protocol errors, which the drivers retry and recover from by themselves,
// only when `transient_failures_for_fault` of them come in a row.

#include <cstdint>
#include <optional>
#include <string>

#include "hardware/devices/device_error.hpp"

namespace patrol {

struct DeviceHealthParams {
  /// Consecutive timeouts or protocol errors (with no success between) that make a
  /// device failed. A single one is routine on a serial line (the driver retried it).
  int transient_failures_for_fault = 3;
};

struct DeviceHealthEvent {
  enum class Kind { kFault, kRecovered };
  Kind kind = Kind::kFault;
  std::string device;                                      ///< e.g. "LMS 200", "PTU"
  DeviceErrorKind error = DeviceErrorKind::kDisconnected;  ///< what failed (kFault events)
  std::string message;      ///< the DeviceError's what() (kFault); "back after 3.2 s" (kRecovered)
  double stamp_s = 0.0;     ///< when it was observed, on the caller's clock
  double down_for_s = 0.0;  ///< kRecovered: time since the fault, s
};

struct DeviceHealthCounters {
  std::uint64_t failures = 0;    ///< DeviceErrors seen
  std::uint64_t faults = 0;      ///< kFault events
  std::uint64_t recoveries = 0;  ///< kRecovered events
};

class DeviceHealth {
 public:
  explicit DeviceHealth(std::string device, DeviceHealthParams params = {});

  /// A call on the device threw `error` at `now_s`. Returns the kFault event when this
  /// failure makes a healthy device failed; nothing while it stays failed.
  std::optional<DeviceHealthEvent> failed(const DeviceError& error, double now_s);
  /// A call on the device succeeded at `now_s` (or the driver reconnected). Returns the
  /// kRecovered event when the device was failed.
  std::optional<DeviceHealthEvent> succeeded(double now_s);

  bool healthy() const { return !down_; }
  /// When the current fault began (meaningless while healthy).
  double down_since_s() const { return down_since_s_; }
  const std::string& device() const { return device_; }
  const DeviceHealthCounters& counters() const { return counters_; }

 private:
  std::string device_;
  DeviceHealthParams params_;
  bool down_ = false;
  double down_since_s_ = 0.0;
  int transient_in_a_row_ = 0;
  DeviceHealthCounters counters_;
};

}  // namespace patrol
