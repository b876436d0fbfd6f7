#pragma once

// A minimal POSIX serial client for the emulator tests: what a driver does, without a
// driver (those come later and get their own tests against the same emulators).

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "hardware/emulators/serial_emulator.hpp"

namespace patrol::emulators::testing {

class PtyClient {
 public:
  PtyClient(const std::string& path, unsigned baud) {
    fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "open " + path);
    set_baud(baud);
  }
  ~PtyClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  PtyClient(const PtyClient&) = delete;
  PtyClient& operator=(const PtyClient&) = delete;

  void set_baud(unsigned baud) {
    termios tio{};
    if (tcgetattr(fd_, &tio) != 0) throw std::system_error(errno, std::generic_category());
    cfmakeraw(&tio);
    cfsetispeed(&tio, termios_speed(baud));
    cfsetospeed(&tio, termios_speed(baud));
    if (tcsetattr(fd_, TCSANOW, &tio) != 0) throw std::system_error(errno, std::generic_category());
  }

  void write(std::span<const std::uint8_t> bytes) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno != EINTR && errno != EAGAIN) {
        throw std::system_error(errno, std::generic_category(), "write");
      }
      if (n > 0) done += static_cast<std::size_t>(n);
    }
  }
  void write(std::string_view text) {
    write(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
  }

  /// Reads until `done(all bytes so far)` is true or `timeout` passes. Returns false on
  /// hang-up (the device went away).
  bool read_until(std::vector<std::uint8_t>& out, std::chrono::milliseconds timeout,
                  const std::function<bool(const std::vector<std::uint8_t>&)>& done) {
    const auto deadline = Clock::now() + timeout;
    std::uint8_t buf[4096];
    while (!done(out)) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
      if (left.count() <= 0) return true;
      pollfd pfd{fd_, POLLIN, 0};
      ::poll(&pfd, 1, static_cast<int>(left.count()));
      if ((pfd.revents & (POLLHUP | POLLERR)) != 0) return false;
      if ((pfd.revents & POLLIN) == 0) continue;
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n < 0 && errno != EAGAIN && errno != EINTR) return false;
      if (n > 0) out.insert(out.end(), buf, buf + n);
    }
    return true;
  }
  std::vector<std::uint8_t> read_for(std::chrono::milliseconds duration) {
    std::vector<std::uint8_t> out;
    read_until(out, duration, [](const auto&) { return false; });
    return out;
  }

 private:
  int fd_ = -1;
};

}  // namespace patrol::emulators::testing
