#pragma once

// SICK LMS 200 emulator on a pseudo-terminal. It speaks the telegram protocol of
// hardware/sick byte for byte, starts as the real device does after power-on (9600 Bd,
// values on request), switches baud rate after its 0xA0 reply has left at the old rate,
// streams 0xB0 scans at the mirror's pace when the line has room (75 revolutions per
// second; a scan takes 1, 2 or 4 of them at 1, 0.5 or 0.25 deg), and takes its ranges
// from a callback so that it can be backed by the simulated world.

#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "hardware/emulators/serial_emulator.hpp"
#include "hardware/sick/lms200_reply.hpp"
#include "hardware/sick/lms200_telegram.hpp"

namespace patrol::emulators {

/// What the range callback is asked for: one scan (or one partial scan).
struct LmsScanRequest {
  Clock::time_point time;       ///< when the mirror swept these beams
  double time_s = 0.0;          ///< the same, seconds since the emulator started
  double first_beam_deg = 0.0;  ///< scanner frame: 0 = rightmost, 90 = straight ahead
  double step_deg = 1.0;
  std::size_t count = 0;
};
/// Ranges in metres, one per beam; NaN, infinite or negative = no return. A vector of
/// another length is padded / cut with "invalid" codes (a bug of the callback, counted).
/// Called on the emulator's thread with its lock held: it must not call the emulator,
/// and should return within a revolution (13 ms) or revolutions are skipped.
using LmsRangeSource = std::function<std::vector<double>(const LmsScanRequest&)>;

struct LmsEmulatorOptions {
  std::string link_path;                          ///< empty: a link in a fresh temporary directory
  LmsRangeSource ranges;                          ///< empty: every beam 4 m
  std::uint64_t seed = 1;                         ///< fault injection is deterministic given this
  sick::Variant variant{180, 50};                 ///< variant at power-on
  sick::Units units = sick::Units::kMillimetres;  ///< units at power-on
  std::string type = "LMS200;30106;V02.10 ";      ///< 0xBA / 0x90 text
  double revolution_hz = 75.0;                    ///< mirror revolutions per second
  std::size_t config_length = 33;                 ///< bytes of the 0x74 block (>= 32)
  /// From the 0x91 reply to the 0x90 power-on telegram (the real device takes longer).
  std::chrono::milliseconds reset_time{200};
};

struct LmsEmulatorCounters {
  std::uint64_t commands = 0;            ///< well-formed host telegrams
  std::uint64_t naks_sent = 0;           ///< for bad CRC and for injected refusals
  std::uint64_t incorrect_commands = 0;  ///< answered with 0x92
  std::uint64_t scans_sent = 0;          ///< 0xB0 telegrams (complete or partial)
  std::uint64_t scans_skipped = 0;       ///< revolutions not sent because the line was busy
  std::uint64_t bad_range_vectors = 0;
};

class Lms200Emulator final : public SerialEmulator {
 public:
  explicit Lms200Emulator(LmsEmulatorOptions options = {});
  ~Lms200Emulator() override;

  LmsEmulatorCounters lms_counters() const;
  sick::BaudRate baud() const;
  sick::Variant variant() const;
  sick::OperatingMode mode() const;
  /// The complete scan the device would measure at `time` (for tests to compare with).
  std::vector<sick::Measurement> expected_scan(Clock::time_point time) const;

 private:
  void on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) override;
  void on_tick(Clock::time_point now) override;
  void on_power_on(Clock::time_point now) override;
  unsigned line_baud() const override;

  void handle(const sick::Telegram& command, Clock::time_point now);
  void reply(const sick::Reply& reply);
  void send_scan(Clock::time_point time, int partial);
  std::vector<sick::Measurement> measure(Clock::time_point time, double first_deg, double step_deg,
                                         std::size_t count) const;

  LmsEmulatorOptions options_;
  Clock::time_point started_;
  sick::TelegramDecoder decoder_{sick::DecoderOptions{.accept_ack_nak = false}};
  LmsEmulatorCounters lms_counters_;
  mutable std::uint64_t bad_range_vectors_ = 0;

  // Device state.
  sick::BaudRate baud_ = sick::BaudRate::k9600;
  std::optional<sick::BaudRate> pending_baud_;  ///< applied once the 0xA0 reply is out
  sick::OperatingMode mode_ = sick::OperatingMode::kOnRequest;
  bool setup_ = false;
  sick::Variant variant_;
  sick::ConfigBlock config_;
  std::optional<Clock::time_point> reboot_at_;
  Clock::time_point next_revolution_;
  std::uint64_t revolution_ = 0;
};

}  // namespace patrol::emulators
