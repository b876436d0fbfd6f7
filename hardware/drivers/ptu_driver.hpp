#pragma once

// A FLIR / Directed Perception pan-tilt unit behind the PanTilt interface, over libserial
// with the ASCII protocol of hardware/ptu. Degrees at the interface, positions (steps)
// on the wire, converted with the resolution and limits the unit reports at start-up.
// One command at a time on the caller's thread, each answered by one line. The protocol
// has no checksum, so every value read is checked for plausibility (within the limits,
// no faster than the commanded speed) and re-read when it is not; a lost or late reply
// is recovered by resynchronising on a query whose answer is known. Facts and what is
// unverified: docs/protocols.md.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "hardware/devices/clock.hpp"
#include "hardware/devices/pan_tilt.hpp"
#include "hardware/drivers/reconnection.hpp"
#include "hardware/drivers/serial_link.hpp"
#include "hardware/ptu/ptu_protocol.hpp"

namespace patrol::drivers {

struct PtuConfig {
  std::string device;    ///< serial device path
  unsigned baud = 9600;  ///< the unit's factory rate [public]
  /// Direction of each axis: +1 when the unit's positive positions turn left (pan) and
  /// look down (tilt), as PanTiltSample counts, else -1. Not published per model:
  /// check on the unit (docs/protocols.md).
  int pan_sign = 1;
  int tilt_sign = 1;
  double max_speed_deg_s = 60.0;  ///< set_speed clamps to this (the unit may allow more)
  /// Acceleration written at start-up, deg/s^2; 0 keeps the unit's own.
  double acceleration_deg_s2 = 0.0;
  double command_timeout_s = 1.0;  ///< one reply (a few ms of processing + the line), s
  double reset_timeout_s = 60.0;   ///< "R" re-calibrates both axes over their full travel, s
  bool reset_on_open = false;      ///< calibrate with "R" at start-up
  int attempts = 3;                ///< tries per command (refused, timed out, garbled)
  /// Slack of the plausibility check of position reads while moving: a reading may lie
  /// this far outside the way from the last reading to the target, and this much farther
  /// from the last than the speed allows, degrees. (At rest a reading must equal the
  /// target exactly.) The protocol has no checksum: a digit changed or lost by the line
  /// is caught by these checks unless its error is within them.
  double plausibility_margin_deg = 0.1;
  /// Time from a query's arrival at the unit to its sampling of the position, s. Not
  /// published; 0 until measured on a unit (docs/protocols.md).
  double sample_latency_s = 0.0;
  double reconnect_initial_s = 0.2;
  double reconnect_max_s = 5.0;
};

struct PtuMetrics {
  ptu::PtuParserCounters parser;  ///< lines, errors, limit hits, echo, overlong lines
  std::uint64_t commands = 0;     ///< command attempts sent
  std::uint64_t retries = 0;
  std::uint64_t refusals = 0;  ///< "!" errors in reply to a command the driver checked
  std::uint64_t timeouts = 0;  ///< attempts without a reply in time
  std::uint64_t garbled = 0;   ///< replies of the wrong form (unparsed, wrong value type)
  std::uint64_t implausible_positions = 0;  ///< position reads re-read (outside limits or too far)
  std::uint64_t resyncs = 0;                ///< resynchronisations after a lost or late reply
  std::uint64_t limit_hits = 0;             ///< unsolicited "!P" / "!T"
  std::uint64_t disconnects = 0;
  std::uint64_t reconnects = 0;
  std::uint64_t reconnect_failures = 0;
};

class PtuDriver final : public PanTilt {
 public:
  /// Does not touch the device: open() does.
  PtuDriver(PtuConfig config, Clock& clock);
  ~PtuDriver() override;
  PtuDriver(const PtuDriver&) = delete;
  PtuDriver& operator=(const PtuDriver&) = delete;

  /// Opens the port, sets terse feedback, no echo, independent control ("FT ED CI"),
  /// optionally resets, reads resolution and limits (PR TR PN PX TN TX) and speeds.
  /// Throws DeviceError.
  void open();
  void close();

  // PanTilt. Every call first reopens a vanished unit (with backoff); the call that
  // first notices the loss throws kDisconnected.
  PanTiltLimits limits() const override;
  void set_speed(double pan_deg_s, double tilt_deg_s) override;
  void move_to(double pan_deg, double tilt_deg) override;
  /// "A": waits for the last move to finish. Throws kFault when a limit switch stopped
  /// an axis since the move began ("!P" / "!T").
  void wait(double timeout_s) override;
  /// Both axes in one query ("PP TP "), stamped when the unit sampled the tilt: the
  /// query's bytes on the line after the write, plus sample_latency_s (closer to the
  /// sampling than the middle of the round trip, which the reply's length would skew).
  PanTiltSample position() override;
  bool moving() override;
  void halt() override;

  /// "R": re-calibrates both axes; blocks until done (reset_timeout_s).
  void reset();
  void set_acceleration(double pan_deg_s2, double tilt_deg_s2);

  /// For a caller that polls while nothing else talks to the unit (the daemon's hardware
  /// strand between stops): notices a hang-up without sending anything, and reopens a
  /// vanished unit when the backoff allows. True when connected. Never throws for the
  /// device: a loss noticed here is not thrown again by the next command.
  bool ensure_connected();

  const ptu::AxisCalibration& calibration(ptu::Axis axis) const;
  PtuMetrics metrics() const;
  bool connected() const { return link_state_.connected(); }

 private:
  void connect();
  void require_connected(const char* what);
  void drop_connection(const std::string& why);
  /// Sends the commands in one write and returns their replies (success or error), one
  /// per command. Skips unsolicited limit hits; throws kTimeout, kProtocol (garbled
  /// line) or kDisconnected.
  std::vector<ptu::PtuReply> exchange(const std::vector<std::string>& commands, double timeout_s);
  /// exchange() with retries until every reply is a success that passes `accept`.
  std::vector<ptu::PtuReply> command(const std::vector<std::string>& commands, const char* what,
                                     const std::function<bool(const ptu::PtuReply&)>& accept,
                                     double timeout_s = -1.0);
  void resync();
  std::optional<ptu::PtuReply> next_reply(double deadline_s);
  /// A position read in steps, stamped with the moment the unit sampled the tilt.
  struct StepReading {
    double stamp_s = 0.0;
    std::int32_t pan = 0;
    std::int32_t tilt = 0;
  };
  /// Reads both axes and checks the reading: within the limits; at rest exactly the
  /// targets; moving, between the last reading and the target and no farther from the
  /// last than the speed allows. Re-reads otherwise; two agreeing reads are believed.
  StepReading read_steps();
  bool axis_plausible(ptu::Axis axis, std::int32_t steps, double dt_s) const;
  bool readings_agree(const StepReading& a, const StepReading& b, double window_s) const;
  /// The current position (read as read_steps() does) as the targets of no move.
  void hold_targets();
  double to_deg(ptu::Axis axis, double steps) const;
  std::int32_t to_steps(ptu::Axis axis, double deg) const;
  double speed_steps(ptu::Axis axis) const;

  PtuConfig config_;
  Clock& clock_;
  SerialLink link_;
  ptu::PtuReplyParser parser_;
  std::vector<ptu::PtuReply> pending_;  ///< parsed lines not consumed yet
  bool needs_resync_ = false;
  Reconnection link_state_;
  PtuMetrics metrics_;

  ptu::AxisCalibration pan_;
  ptu::AxisCalibration tilt_;
  std::int32_t pan_speed_ = 0;  ///< steps/s, as last set or read
  std::int32_t tilt_speed_ = 0;
  std::int32_t pan_target_ = 0;  ///< steps, of the last move
  std::int32_t tilt_target_ = 0;
  std::optional<StepReading> last_read_;  ///< last accepted reading
  bool at_rest_ = false;                  ///< no move since the unit was seen at its targets
  std::optional<ptu::Axis> limit_hit_;    ///< a limit switch stopped this axis since the last move
};

}  // namespace patrol::drivers
