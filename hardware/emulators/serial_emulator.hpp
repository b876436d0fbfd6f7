#pragma once

// A serial device on a pseudo-terminal: the common part of the protocol emulators. It
// owns the pty and a thread that reads what the host writes, lets the device model
// answer, and writes the answer paced at the device's baud rate (a pty has no baud
// limit, a real line does), through fault injection; the host's bytes reach the model
// at the line rate too. The host opens device_path(), a
// symlink to the pty's slave side, the way udev gives a USB-serial adapter a stable
// name; disappear() and reappear() model unplugging and plugging the device.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

namespace patrol::emulators {

using Clock = std::chrono::steady_clock;

/// Faults the emulators inject. Probabilities are per byte sent or per command received.
struct FaultSettings {
  double corrupt_byte_probability = 0.0;  ///< a sent byte is xor-ed with a random non-zero byte
  double drop_byte_probability = 0.0;     ///< a sent byte is lost
  double refuse_probability = 0.0;        ///< a command is refused (LMS: NAK; PTU: "!" error)
  bool silent = false;                    ///< commands are read and ignored, nothing is sent
};

struct EmulatorCounters {
  std::uint64_t bytes_in = 0;   ///< bytes the host wrote (all of them)
  std::uint64_t bytes_out = 0;  ///< bytes put on the line (after faults)
  std::uint64_t corrupted_bytes = 0;
  std::uint64_t dropped_bytes = 0;
  std::uint64_t refused_commands = 0;  ///< refusals injected by refuse_probability
  std::uint64_t mismatched_bytes = 0;  ///< host bytes lost because the host's baud differs
  std::uint64_t disappearances = 0;
};

class SerialEmulator {
 public:
  SerialEmulator(const SerialEmulator&) = delete;
  SerialEmulator& operator=(const SerialEmulator&) = delete;
  virtual ~SerialEmulator();

  /// The path the host opens (a symlink to the current pty slave).
  const std::string& device_path() const { return link_path_; }

  void set_faults(const FaultSettings& faults);
  FaultSettings faults() const;
  EmulatorCounters counters() const;

  /// Unplugs the device: the pty closes (the host's fd reports hang-up / EIO) and the
  /// path disappears until reappear(), which brings a fresh pty behind the same path
  /// with the device in its power-on state.
  void disappear();
  void reappear();
  bool present() const;
  /// A power glitch: the device reboots into its power-on state while its port stays
  /// (the USB-serial adapter kept power); output in flight is lost.
  void power_cycle();

 protected:
  /// `link_path` empty: a fresh temporary directory holds a link named `name`.
  SerialEmulator(const std::string& name, std::string link_path, std::uint64_t seed);

  /// Derived constructors call start() last and derived destructors stop() first, so
  /// the thread never sees a half-built or half-destroyed device model.
  void start();
  void stop();

  // Device model hooks, called on the emulator thread with mutex_ held.
  virtual void on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) = 0;
  virtual void on_tick(Clock::time_point now) = 0;
  /// Resets the model to its power-on state (start and reappear()).
  virtual void on_power_on(Clock::time_point now) = 0;
  /// The device's line rate now, bits per second (8N1: 10 bits per byte).
  virtual unsigned line_baud() const = 0;

  /// Queues bytes for paced output (dropped while silent or absent).
  void send(std::span<const std::uint8_t> bytes);
  void send(std::string_view text);
  /// True when everything queued has left the line.
  bool output_idle(Clock::time_point now) const;
  bool chance(double probability);

  mutable std::mutex mutex_;  ///< guards everything below and the derived model
  FaultSettings faults_;
  EmulatorCounters counters_;

 private:
  void run();
  void open_pty();
  void close_pty();
  void pump_output(Clock::time_point now);
  bool host_baud_matches() const;

  std::string link_path_;
  std::string temp_dir_;  ///< removed on destruction when we created it
  int master_fd_ = -1;
  int slave_fd_ = -1;  ///< kept open so the master never sees EIO between host opens
  /// Host bytes with the time each has fully arrived at the line rate: the model sees a
  /// byte only then, as a device on a real line would.
  std::deque<std::pair<Clock::time_point, std::uint8_t>> in_;
  Clock::time_point in_free_at_{};
  std::vector<std::uint8_t> out_;  ///< queued output
  std::size_t out_head_ = 0;
  Clock::time_point line_free_at_{};
  std::mt19937_64 rng_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

/// The termios speed constant of a rate in bits per second (0 if termios has none).
unsigned termios_speed(unsigned bits_per_second);

}  // namespace patrol::emulators
