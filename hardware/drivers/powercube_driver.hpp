#pragma once

// An Amtec PowerCube wrist (the paper's pan-tilt, Sec. VI-A: two rotary modules on one
// RS-232 line) behind the PanTilt interface, with the M5 frames of hardware/powercube.
// One request, one echoed reply, on the caller's thread: degrees at the interface,
// radians on the wire. Moves are ramp motions at the max velocity set_speed() writes;
// wait() and moving() poll the modules' state; positions are stamped when the tilt
// module sampled (the write time plus the query's bytes on the line). Built from the
// public facts of docs/protocols.md ("Amtec PowerCube") and checked against the
// emulator only: the module's reply timing, its reaction to a bad BCC and the state
// bits are unverified without a unit.

#include <cstdint>
#include <optional>
#include <string>

#include "hardware/devices/clock.hpp"
#include "hardware/devices/pan_tilt.hpp"
#include "hardware/drivers/reconnection.hpp"
#include "hardware/drivers/serial_link.hpp"
#include "hardware/powercube/powercube_protocol.hpp"

namespace patrol::drivers {

struct PowerCubeConfig {
  std::string device;    ///< serial device path
  unsigned baud = 9600;  ///< the modules' RS-232 rate (configurable on the modules)
  int pan_id = 11;       ///< module ids are per installation (CARMEN used 11 and 12)
  int tilt_id = 12;
  /// +1 when the module's positive direction turns left (pan) / looks down (tilt), as
  /// PanTiltSample counts, else -1 [unverified per installation].
  int pan_sign = 1;
  int tilt_sign = 1;
  double max_speed_deg_s = 60.0;   ///< set_speed clamps to this
  double command_timeout_s = 0.2;  ///< one reply: 11 bytes at 9600 Bd take 11 ms
  int attempts = 3;                ///< tries per request (no reply, a damaged reply)
  /// Drop replies whose BCC does not match. Whether modules send the vendor host
  /// library's BCC is unverified: a unit whose every reply fails it needs false.
  bool require_checksum = true;
  double poll_period_s = 0.02;  ///< wait(): state polls this often, s
  double reconnect_initial_s = 0.2;
  double reconnect_max_s = 5.0;
};

struct PowerCubeMetrics {
  powercube::DecoderCounters decoder;
  std::uint64_t requests = 0;  ///< request attempts sent
  std::uint64_t retries = 0;
  std::uint64_t timeouts = 0;    ///< attempts without a matching reply in time
  std::uint64_t unexpected = 0;  ///< well-formed frames that answer nothing we asked
  std::uint64_t limit_hits = 0;  ///< moves stopped at a module's soft limit
  std::uint64_t disconnects = 0;
  std::uint64_t reconnects = 0;
  std::uint64_t reconnect_failures = 0;
};

class PowerCubeDriver final : public PanTilt {
 public:
  /// Does not touch the device: open() does.
  PowerCubeDriver(PowerCubeConfig config, Clock& clock);
  ~PowerCubeDriver() override;
  PowerCubeDriver(const PowerCubeDriver&) = delete;
  PowerCubeDriver& operator=(const PowerCubeDriver&) = delete;

  /// Opens the port, resets both modules (clears an error), reads their soft limits and
  /// writes the max velocity. Throws DeviceError.
  void open();
  void close();

  // PanTilt. Every call first reopens a vanished line (with backoff); the call that
  // first notices the loss throws kDisconnected.
  PanTiltLimits limits() const override;
  void set_speed(double pan_deg_s, double tilt_deg_s) override;
  void move_to(double pan_deg, double tilt_deg) override;
  /// Polls both modules' state until neither is in motion; throws kFault when a module
  /// reports an error or the move stopped at a soft limit.
  void wait(double timeout_s) override;
  PanTiltSample position() override;
  bool moving() override;
  void halt() override;

  /// As PtuDriver::ensure_connected: reopen when the backoff allows; true when connected.
  bool ensure_connected();
  bool connected() const { return link_state_.connected(); }
  PowerCubeMetrics metrics() const;

 private:
  struct Axis {
    int id = 0;
    int sign = 1;
    double min_deg = 0.0;  ///< in PanTiltSample's direction
    double max_deg = 0.0;
  };
  void connect();
  void require_connected(const char* what);
  void drop_connection(const std::string& why);
  /// Sends `request` and returns the reply echoing its command (and `parameter`);
  /// `*sent_s` gets the time the write finished. Throws kTimeout / kDisconnected.
  powercube::Message transact(const powercube::Message& request,
                              std::optional<std::uint8_t> parameter, double* sent_s = nullptr);
  double read_float(const Axis& axis, std::uint8_t parameter, double* sampled_s = nullptr);
  std::uint32_t read_state(const Axis& axis);

  PowerCubeConfig config_;
  Clock& clock_;
  SerialLink link_;
  powercube::FrameDecoder decoder_;
  Axis pan_;
  Axis tilt_;
  Reconnection link_state_;
  PowerCubeMetrics metrics_;
};

}  // namespace patrol::drivers
