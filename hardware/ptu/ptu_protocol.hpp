#pragma once

// FLIR / Directed Perception PTU ASCII protocol (PTU-D46 family): command formatting and
// an incremental reply parser. Pure: no I/O, no clocks. Positions are degrees at this
// API and steps ("positions") on the wire; the conversion uses the resolution the unit
// reports (PR/TR, arc-seconds per position). Facts and sources: docs/protocols.md.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace patrol::ptu {

enum class Axis { kPan, kTilt };

/// Every command ends with this delimiter (the unit accepts space or CR). Space lets
/// several commands share one write, as in "FT ED CI ".
inline constexpr char kDelimiter = ' ';

/// The start-up sequence, one command per entry, each answered by one reply: FT terse
/// feedback, ED no host echo, CI independent (position) control mode.
std::vector<std::string> startup_commands();

std::string format_resolution_query(Axis axis);  ///< "PR " / "TR ": arc-seconds per position
std::string format_min_query(Axis axis);         ///< "PN " / "TN ": minimum position, steps
std::string format_max_query(Axis axis);         ///< "PX " / "TX ": maximum position, steps
std::string format_position(Axis axis, std::int32_t steps);             ///< "PP<n> " / "TP<n> "
std::string format_position_query(Axis axis);                           ///< "PP " / "TP "
std::string format_speed(Axis axis, std::int32_t steps_per_s);          ///< "PS<n> " / "TS<n> "
std::string format_speed_query(Axis axis);                              ///< "PS " / "TS "
std::string format_acceleration(Axis axis, std::int32_t steps_per_s2);  ///< "PA<n> " / "TA<n> "
std::string format_await();          ///< "A ": reply only when the last move finished
std::string format_halt();           ///< "H ": stop both axes
std::string format_halt(Axis axis);  ///< "HP " / "HT "
std::string format_reset();          ///< "R ": re-calibrate both axes

/// A requested angle or rate the unit cannot take, with the reason.
class PtuRangeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Conversion of one axis between degrees and steps, from what the unit reported.
struct AxisCalibration {
  double arcsec_per_step = 0.0;  ///< from PR/TR, arc-seconds per position (> 0)
  std::int32_t min_steps = 0;    ///< from PN/TN
  std::int32_t max_steps = 0;    ///< from PX/TX

  double degrees_per_step() const { return arcsec_per_step / 3600.0; }
  double to_degrees(std::int32_t steps) const { return steps * degrees_per_step(); }
  /// The nearest step to `deg`; throws PtuRangeError outside [min_steps, max_steps].
  std::int32_t to_steps(double deg) const;
  /// A rate in degrees/s (or /s^2) as whole steps/s, at least 1; throws PtuRangeError
  /// for a rate that is not positive and finite.
  std::int32_t rate_to_steps(double deg_per_s) const;
};

/// Commands from degrees, through an axis calibration.
std::string format_position_deg(Axis axis, double deg, const AxisCalibration& calibration);
std::string format_speed_deg(Axis axis, double deg_per_s, const AxisCalibration& calibration);
std::string format_acceleration_deg(Axis axis, double deg_per_s2,
                                    const AxisCalibration& calibration);

/// One line from the unit.
struct PtuReply {
  enum class Kind {
    kSuccess,   ///< "*" or "* value": `text` is the value part, possibly empty
    kError,     ///< "! message": `text` is the message
    kLimitHit,  ///< unsolicited "!P" / "!T": `axis` says which
    kUnparsed,  ///< a line with neither marker (banner, noise): `text` is the line
  };
  Kind kind = Kind::kUnparsed;
  std::string text;
  std::optional<Axis> axis;

  /// The first number in `text` (a query's value, e.g. "185.1428" or "-3090").
  std::optional<double> number() const;
  /// The value as an integer step count, if it is one.
  std::optional<std::int32_t> integer() const;
};

struct PtuParserCounters {
  std::uint64_t replies = 0;  ///< success + error lines
  std::uint64_t errors = 0;
  std::uint64_t limit_hits = 0;
  std::uint64_t unparsed_lines = 0;
  std::uint64_t echo_bytes = 0;      ///< text before the marker (the unit's echo when on)
  std::uint64_t overlong_lines = 0;  ///< lines dropped for exceeding kMaxLineLength
};

/// Splits the byte stream into lines (CR, LF or CR LF) and classifies them. Robust to
/// any chunking; never holds more than kMaxLineLength bytes.
class PtuReplyParser {
 public:
  static constexpr std::size_t kMaxLineLength = 256;

  void feed(std::string_view bytes, std::vector<PtuReply>& replies);
  std::vector<PtuReply> feed(std::string_view bytes);
  void reset();
  std::size_t buffered() const { return line_.size(); }
  const PtuParserCounters& counters() const { return counters_; }

 private:
  void finish_line(std::vector<PtuReply>& replies);

  std::string line_;
  bool discarding_ = false;  ///< inside an overlong line, until its end
  PtuParserCounters counters_;
};

/// Classifies one complete line (without its terminator); updates nothing.
PtuReply classify_line(std::string_view line);

}  // namespace patrol::ptu
