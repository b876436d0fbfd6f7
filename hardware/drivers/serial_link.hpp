#pragma once

// One serial port through libserial, as the drivers need it: open at a rate, change the
// rate, write, wait for bytes with a timeout and tell a timeout from a hang-up (a
// USB-serial adapter unplugged, an emulator's pty closed). 8N1, no flow control, and the
// modem-control lines (DTR/RTS) are never touched: their ioctls fail on pseudo-terminals
// and some RS-232 adapters, and neither device needs them.

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace LibSerial {
class SerialPort;
}

namespace patrol::drivers {

class SerialLink {
 public:
  /// `device` names the device in error messages (e.g. "LMS 200").
  explicit SerialLink(std::string device);
  ~SerialLink();
  SerialLink(const SerialLink&) = delete;
  SerialLink& operator=(const SerialLink&) = delete;

  /// Opens `path` at `bits_per_second`, 8N1. Throws DeviceError kDisconnected when the
  /// port cannot be opened or configured (missing device, permissions), naming the path.
  void open(const std::string& path, unsigned bits_per_second);
  void close();
  bool is_open() const;
  const std::string& path() const { return path_; }

  /// Changes the rate of the open port. Throws DeviceError kDisconnected on failure and
  /// std::invalid_argument for a rate termios has no constant for.
  void set_baud(unsigned bits_per_second);
  unsigned baud() const { return baud_; }

  /// Writes everything. Throws DeviceError kDisconnected when the port is gone.
  void write(std::span<const std::uint8_t> bytes);
  void write(std::string_view text);

  enum class ReadStatus { kData, kTimeout, kHangUp };
  /// Waits up to `timeout_s` for input and appends what is there to `out`.
  ReadStatus read(std::vector<std::uint8_t>& out, double timeout_s);
  /// Takes what input is there without waiting (appended to `out`): kHangUp when the
  /// port has hung up, which a closed pty or unplugged adapter shows only once the
  /// bytes before it are read; kData or kTimeout otherwise. For devices that talk only
  /// when asked (at most a few reads).
  ReadStatus drain(std::vector<std::uint8_t>& out);
  /// Drops input the kernel holds (stale replies before a fresh start).
  void discard_input();

  /// Seconds one byte takes on the line at the current rate (8N1: 10 bits).
  double byte_time_s() const { return baud_ > 0 ? 10.0 / baud_ : 0.0; }

 private:
  [[noreturn]] void fail(const std::string& what, const std::exception& e);

  std::string device_;
  std::string path_;
  unsigned baud_ = 0;
  std::unique_ptr<LibSerial::SerialPort> port_;
};

}  // namespace patrol::drivers
