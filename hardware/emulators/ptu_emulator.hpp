#pragma once

// FLIR / Directed Perception PTU emulator on a pseudo-terminal: 9600 8N1, commands
// ended by space or CR, echo and verbose feedback at power-on (the host sends
// "FT ED CI"), motion at the commanded speed, "A" holding back the reply and all later
// commands until the motion is done, and injectable unsolicited limit hits.

#include <chrono>
#include <deque>
#include <optional>
#include <string>

#include "hardware/emulators/serial_emulator.hpp"
#include "hardware/ptu/ptu_protocol.hpp"

namespace patrol::emulators {

struct PtuAxisOptions {
  double arcsec_per_step = 185.1428;  ///< reported by PR/TR
  std::int32_t min_steps = -3090;     ///< reported by PN/TN
  std::int32_t max_steps = 3090;      ///< reported by PX/TX
  std::int32_t speed = 1000;          ///< steps/s at power-on
  std::int32_t max_speed = 5000;      ///< steps/s; above is an error
  std::int32_t acceleration = 2000;   ///< steps/s^2 (stored and reported; motion ignores it)
};

struct PtuEmulatorOptions {
  std::string link_path;  ///< empty: a link in a fresh temporary directory
  std::uint64_t seed = 1;
  PtuAxisOptions pan;
  /// The PTU-D46's tilt: a quarter of the pan step, about -42..+28 deg.
  PtuAxisOptions tilt{46.2857, -3270, 2180, 1000, 5000, 2000};
  std::chrono::milliseconds reset_time{300};  ///< duration of "R" (the real unit: seconds)
  /// Sent when the unit comes back after reappear().
  std::string banner = "Pan-Tilt Controller emulator (patrold)";
};

class PtuEmulator final : public SerialEmulator {
 public:
  explicit PtuEmulator(PtuEmulatorOptions options = {});
  ~PtuEmulator() override;

  /// Sends "!P" / "!T" as a unit hitting its limit switch does, and stops that axis.
  void inject_limit_hit(ptu::Axis axis);
  /// Current position, steps (fractional while moving).
  double position_steps(ptu::Axis axis) const;
  bool echo() const;
  bool terse() const;
  std::uint64_t commands() const;

 private:
  struct AxisState {
    PtuAxisOptions limits;
    double position = 0.0;  ///< steps
    std::int32_t target = 0;
    std::int32_t speed = 0;
    std::int32_t acceleration = 0;
  };

  void on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) override;
  void on_tick(Clock::time_point now) override;
  void on_power_on(Clock::time_point now) override;
  unsigned line_baud() const override { return 9600; }

  void execute(const std::string& command, Clock::time_point now);
  void process_queue(Clock::time_point now);
  bool moving() const;
  void ok(const std::string& value = {});
  void error(const std::string& message);
  AxisState& axis(char letter) { return letter == 'P' ? pan_ : tilt_; }

  PtuEmulatorOptions options_;
  AxisState pan_;
  AxisState tilt_;
  bool echo_ = true;
  bool terse_ = false;
  std::string token_;
  bool token_overflow_ = false;
  std::deque<std::string> queue_;  ///< commands waiting behind "A" or "R"
  bool awaiting_ = false;
  std::optional<Clock::time_point> reset_until_;
  Clock::time_point last_tick_;
  std::uint64_t commands_ = 0;
  bool powered_once_ = false;
};

}  // namespace patrol::emulators
