#include "hardware/emulators/serial_emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <stdexcept>
#include <system_error>

namespace patrol::emulators {

namespace {
// Output leaves in chunks of about this duration: fine enough that the host sees the
// device's byte rate, coarse enough not to wake the thread per byte at 500 kBd.
constexpr auto kChunk = std::chrono::milliseconds(2);
constexpr int kPollMs = 2;  // loop period when idle: bounds the latency of ticks
}  // namespace

unsigned termios_speed(unsigned bits_per_second) {
  switch (bits_per_second) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 500000:
      return B500000;
    default:
      return 0;
  }
}

SerialEmulator::SerialEmulator(const std::string& name, std::string link_path, std::uint64_t seed)
    : link_path_(std::move(link_path)), rng_(seed) {
  if (link_path_.empty()) {
    std::string templ = "/tmp/patrol-emu-XXXXXX";
    if (mkdtemp(templ.data()) == nullptr) {
      throw std::system_error(errno, std::generic_category(), "mkdtemp for emulator");
    }
    temp_dir_ = templ;
    link_path_ = temp_dir_ + "/" + name;
  }
}

SerialEmulator::~SerialEmulator() {
  stop();
  close_pty();
  if (!temp_dir_.empty()) ::rmdir(temp_dir_.c_str());
}

void SerialEmulator::open_pty() {
  // Raw from the start: the slave's line discipline must not echo or translate the
  // binary telegrams before the host configures the port. The speed is left at the
  // kernel default (38400), so a host that forgets to set its baud rate sees garbage,
  // as it would on a real port.
  termios tio{};
  cfmakeraw(&tio);
  cfsetispeed(&tio, B38400);
  cfsetospeed(&tio, B38400);
  char slave_name[256] = {};
  if (openpty(&master_fd_, &slave_fd_, slave_name, &tio, nullptr) != 0) {
    throw std::system_error(errno, std::generic_category(), "openpty");
  }
  const int flags = fcntl(master_fd_, F_GETFL);
  fcntl(master_fd_, F_SETFL, flags | O_NONBLOCK);
  // Not inherited by processes the emulator's owner starts (a test forking patrold): a
  // child holding a copy of the master would keep the pty alive after disappear(), and
  // the host would never see the hang-up of an unplugged device.
  fcntl(master_fd_, F_SETFD, FD_CLOEXEC);
  fcntl(slave_fd_, F_SETFD, FD_CLOEXEC);
  // Replace the link atomically so a reopening host never sees a dangling one.
  const std::string tmp = link_path_ + ".new";
  ::unlink(tmp.c_str());
  if (::symlink(slave_name, tmp.c_str()) != 0 || ::rename(tmp.c_str(), link_path_.c_str()) != 0) {
    const int err = errno;
    close_pty();
    throw std::system_error(err, std::generic_category(), "link " + link_path_);
  }
}

void SerialEmulator::close_pty() {
  if (master_fd_ >= 0) ::close(master_fd_);
  if (slave_fd_ >= 0) ::close(slave_fd_);
  master_fd_ = slave_fd_ = -1;
  ::unlink(link_path_.c_str());
}

void SerialEmulator::start() {
  std::lock_guard lock(mutex_);
  open_pty();
  on_power_on(Clock::now());
  running_ = true;
  thread_ = std::thread([this] { run(); });
}

void SerialEmulator::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void SerialEmulator::set_faults(const FaultSettings& faults) {
  std::lock_guard lock(mutex_);
  faults_ = faults;
}

FaultSettings SerialEmulator::faults() const {
  std::lock_guard lock(mutex_);
  return faults_;
}

EmulatorCounters SerialEmulator::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

void SerialEmulator::disappear() {
  std::lock_guard lock(mutex_);
  if (master_fd_ < 0) return;
  close_pty();
  out_.clear();
  out_head_ = 0;
  in_.clear();
  ++counters_.disappearances;
}

void SerialEmulator::reappear() {
  std::lock_guard lock(mutex_);
  if (master_fd_ >= 0) return;
  open_pty();
  line_free_at_ = Clock::now();
  on_power_on(Clock::now());
}

void SerialEmulator::power_cycle() {
  std::lock_guard lock(mutex_);
  out_.clear();
  out_head_ = 0;
  in_.clear();
  on_power_on(Clock::now());
}

bool SerialEmulator::present() const {
  std::lock_guard lock(mutex_);
  return master_fd_ >= 0;
}

void SerialEmulator::send(std::span<const std::uint8_t> bytes) {
  if (faults_.silent || master_fd_ < 0) return;
  out_.insert(out_.end(), bytes.begin(), bytes.end());
}

void SerialEmulator::send(std::string_view text) {
  send(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
}

bool SerialEmulator::output_idle(Clock::time_point now) const {
  return out_head_ == out_.size() && now >= line_free_at_;
}

bool SerialEmulator::chance(double probability) {
  if (probability <= 0.0) return false;
  return std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < probability;
}

bool SerialEmulator::host_baud_matches() const {
  termios tio{};
  if (slave_fd_ < 0 || tcgetattr(slave_fd_, &tio) != 0) return true;
  return cfgetospeed(&tio) == termios_speed(line_baud());
}

void SerialEmulator::pump_output(Clock::time_point now) {
  if (out_head_ == out_.size()) {
    out_.clear();
    out_head_ = 0;
    return;
  }
  // Bytes follow the line's schedule (line_free_at_ advances by their duration), so the
  // average rate is exact even though the thread wakes at millisecond granularity; a
  // chunk may leave up to kSlack before its slot.
  constexpr auto kSlack = std::chrono::milliseconds(1);
  if (now + kSlack < line_free_at_) return;
  if (line_free_at_ < now - kChunk) line_free_at_ = now;  // the line was idle
  const double byte_s = 10.0 / line_baud();               // 8N1: start + 8 data + stop bits
  const auto chunk_bytes = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::chrono::duration<double>(kChunk).count() / byte_s));
  const bool garble = !host_baud_matches();
  std::vector<std::uint8_t> chunk;
  std::size_t taken = 0;
  while (taken < chunk_bytes && out_head_ + taken < out_.size()) {
    std::uint8_t b = out_[out_head_ + taken];
    ++taken;
    if (chance(faults_.drop_byte_probability)) {
      ++counters_.dropped_bytes;
      continue;
    }
    if (chance(faults_.corrupt_byte_probability)) {
      b = static_cast<std::uint8_t>(b ^ std::uniform_int_distribution<unsigned>(1, 255)(rng_));
      ++counters_.corrupted_bytes;
    }
    // A host at another baud rate samples the wrong bits: deliver noise instead.
    if (garble) b = static_cast<std::uint8_t>(~b ^ 0x5A);
    chunk.push_back(b);
  }
  std::size_t written = 0;
  while (written < chunk.size()) {
    const ssize_t n = ::write(master_fd_, chunk.data() + written, chunk.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      break;  // pty buffer full (host not reading): the rest is lost, as on a real line
    }
    written += static_cast<std::size_t>(n);
  }
  counters_.bytes_out += written;
  out_head_ += taken;
  line_free_at_ += std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(static_cast<double>(taken) * byte_s));
}

void SerialEmulator::run() {
  std::vector<std::uint8_t> buffer(4096);
  while (running_) {
    int fd = -1;
    {
      std::lock_guard lock(mutex_);
      fd = master_fd_;
    }
    if (fd < 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(kPollMs));
      continue;
    }
    int timeout_ms = kPollMs;
    {
      std::lock_guard lock(mutex_);
      const auto until = [](Clock::time_point t) {
        const auto wait = std::chrono::ceil<std::chrono::milliseconds>(t - Clock::now());
        return static_cast<int>(std::clamp<std::int64_t>(wait.count() - 1, 0, kPollMs));
      };
      if (out_head_ < out_.size()) timeout_ms = until(line_free_at_);
      if (!in_.empty()) timeout_ms = std::min(timeout_ms, until(in_.front().first));
    }
    pollfd pfd{fd, POLLIN, 0};
    ::poll(&pfd, 1, timeout_ms);
    std::lock_guard lock(mutex_);
    if (master_fd_ != fd) continue;  // disappeared meanwhile
    const Clock::time_point now = Clock::now();
    if ((pfd.revents & POLLIN) != 0) {
      const ssize_t n = ::read(fd, buffer.data(), buffer.size());
      if (n > 0) {
        const auto count = static_cast<std::size_t>(n);
        counters_.bytes_in += count;
        if (faults_.silent) {
          // A hung device: what the host writes is lost.
        } else if (!host_baud_matches()) {
          counters_.mismatched_bytes += count;  // the device cannot frame these
        } else {
          // A pty delivers the host's bytes at once; on a line each takes its time.
          const auto byte_time = std::chrono::duration_cast<Clock::duration>(
              std::chrono::duration<double>(10.0 / line_baud()));
          for (std::size_t i = 0; i < count; ++i) {
            in_free_at_ = std::max(in_free_at_, now) + byte_time;
            in_.push_back({in_free_at_, buffer[i]});
          }
        }
      }
    }
    // Hand the device model the bytes that have fully arrived by now.
    std::size_t arrived = 0;
    while (arrived < in_.size() && in_[arrived].first <= now) ++arrived;
    if (arrived > 0) {
      std::vector<std::uint8_t> bytes(arrived);
      for (std::size_t i = 0; i < arrived; ++i) bytes[i] = in_[i].second;
      in_.erase(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(arrived));
      on_input(bytes, now);
    }
    on_tick(now);
    pump_output(now);
  }
}

}  // namespace patrol::emulators
