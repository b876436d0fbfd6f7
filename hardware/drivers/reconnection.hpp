#pragma once

// The connection policy the serial pan-tilt drivers share (PtuDriver, PowerCubeDriver):
// a link that goes away (a USB-serial adapter unplugged) is reported once as
// DeviceError kDisconnected, and from then on each call reopens the device when the
// backoff allows, so an absent device costs a few failed opens per minute and a device
// plugged back in is found within the longest backoff wait. Counts what happened.

#include <cstdint>
#include <functional>
#include <string>

#include "hardware/devices/clock.hpp"
#include "hardware/drivers/backoff.hpp"

namespace patrol::drivers {

class Reconnection {
 public:
  /// `device` names the device in errors; waits between reopenings double from
  /// `initial_s` to `max_s`.
  Reconnection(std::string device, double initial_s, double max_s);

  bool connected() const { return connected_; }
  const std::string& last_error() const { return last_error_; }

  /// connect() has opened the port and starts talking to the device.
  void opening();
  /// connect() finished: the backoff starts afresh; a reopening is counted.
  void opened();
  /// connect() failed after opening(): down again (the caller throws).
  void open_failed();
  /// The driver closed the link on purpose (not counted).
  void closed() { connected_ = false; }
  /// The link went away (hang-up, failed write); the caller throws kDisconnected now.
  /// Counted once per connection.
  void lost(const std::string& why);

  /// Before every device call: returns when connected; otherwise, when the backoff
  /// allows, calls `connect` (which calls opening() and opened(), or throws
  /// DeviceError), else throws kDisconnected saying when the next attempt comes.
  void require(const char* what, Clock& clock, const std::function<void()>& connect);
  /// require() for a caller that polls (the daemon's hardware strand): false instead of
  /// a DeviceError.
  bool ensure(Clock& clock, const std::function<void()>& connect);

  std::uint64_t disconnects() const { return disconnects_; }
  std::uint64_t reconnects() const { return reconnects_; }
  std::uint64_t reconnect_failures() const { return reconnect_failures_; }

 private:
  std::string device_;
  Backoff backoff_;
  bool connected_ = false;
  bool ever_connected_ = false;
  std::string last_error_ = "not opened";
  std::uint64_t disconnects_ = 0;
  std::uint64_t reconnects_ = 0;
  std::uint64_t reconnect_failures_ = 0;
};

}  // namespace patrol::drivers
