#include "hardware/drivers/lms200_driver.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <stdexcept>
#include <variant>

#include "hardware/devices/device_error.hpp"

namespace patrol::drivers {

using namespace patrol::sick;
using SteadyTime = std::chrono::steady_clock;

namespace {

constexpr const char* kDevice = "LMS 200";
constexpr double kRevolutionHz = 75.0;  ///< mirror revolutions per second [public]
/// The LMS applies a new rate once its 0xA0 reply has left; a command sent at the new
/// rate before then is lost, so the driver waits this long after switching, s.
constexpr double kBaudSettleS = 0.02;
/// Largest range a LaserLine carries (uint16 millimetres).
constexpr std::uint32_t kMaxLineRangeMm = 65535;
/// Replies and ACK/NAK nobody waits for are kept up to this many (stale after a timeout).
constexpr std::size_t kMaxInbox = 64;
/// The telegram bytes around the payload: STX, address, 2 length bytes, 2 CRC bytes.
constexpr std::size_t kFrameOverhead = kHeaderLength + kCrcLength;

[[noreturn]] void raise(DeviceErrorKind kind, const std::string& message) {
  throw DeviceError(kind, kDevice, message);
}

/// Mirror revolutions per complete scan: 1 deg in one, 0.5 deg interlaces two, 0.25 four.
int revolutions(const Variant& v) { return std::max(1, 100 / v.resolution_cdeg); }

patrol::NoReturn to_core(sick::NoReturn reason) {
  switch (reason) {
    case sick::NoReturn::kNone:
      return patrol::NoReturn::kNone;
    case sick::NoReturn::kDazzled:
      return patrol::NoReturn::kDazzled;
    case sick::NoReturn::kOverflow:
    case sick::NoReturn::kBeyondRange:
      return patrol::NoReturn::kMaxRange;
    case sick::NoReturn::kLowSignal:
      return patrol::NoReturn::kLowSignal;
    case sick::NoReturn::kReadError:
      return patrol::NoReturn::kReadError;
    case sick::NoReturn::kInvalid:
    case sick::NoReturn::kReservedCode:
      return patrol::NoReturn::kInvalid;
  }
  return patrol::NoReturn::kInvalid;
}

std::string hex(std::uint8_t b) {
  char text[8];
  std::snprintf(text, sizeof text, "0x%02X", b);
  return text;
}

}  // namespace

LaserLine lms200_laser_line(const std::vector<Measurement>& values, Units units,
                            const Variant& variant, double stamp_s, std::uint64_t* clipped) {
  LaserLine line;
  line.stamp_s = stamp_s;
  line.first_angle_deg = variant.first_beam_deg() - 90.0;
  line.step_deg = variant.step_deg();
  line.range_mm.assign(values.size(), 0);
  line.no_return.assign(values.size(), patrol::NoReturn::kInvalid);
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::optional<std::uint32_t> mm = values[i].range_mm(units);
    if (!mm) {
      line.no_return[i] = to_core(values[i].no_return);
    } else if (*mm == 0) {
      line.no_return[i] = patrol::NoReturn::kInvalid;
    } else if (*mm > kMaxLineRangeMm) {
      line.no_return[i] = patrol::NoReturn::kMaxRange;
      if (clipped != nullptr) ++*clipped;
    } else {
      line.range_mm[i] = static_cast<std::uint16_t>(*mm);
      line.no_return[i] = patrol::NoReturn::kNone;
    }
  }
  return line;
}

Lms200Driver::Lms200Driver(Lms200Config config, Clock& clock)
    : config_(std::move(config)),
      clock_(clock),
      link_(kDevice),
      backoff_(config_.reconnect_initial_s, config_.reconnect_max_s) {
  if (!config_.variant.supported()) {
    throw std::invalid_argument("LMS 200: no variant " + std::to_string(config_.variant.angle_deg) +
                                " deg at " + std::to_string(config_.variant.step_deg()) +
                                " deg (100 deg at 0.25/0.5/1, 180 deg at 0.5/1)");
  }
  if (config_.partial_scans && config_.variant.resolution_cdeg != 25) {
    throw std::invalid_argument("LMS 200: partial scans (mode 0x2A) exist only at 0.25 deg");
  }
  if (config_.units != Units::kMillimetres && config_.units != Units::kCentimetres) {
    throw std::invalid_argument("LMS 200: units must be mm or cm");
  }
  if (config_.attempts < 1) throw std::invalid_argument("LMS 200: attempts must be at least 1");
  if (config_.password.size() != 8) {
    throw std::invalid_argument("LMS 200: the setup password has 8 characters");
  }
}

Lms200Driver::~Lms200Driver() { close(); }

// ---- Connection --------------------------------------------------------------------------

void Lms200Driver::open() {
  const std::lock_guard api(api_mutex_);
  connect();
}

void Lms200Driver::close() {
  const std::lock_guard api(api_mutex_);
  if (connected()) {
    try {
      // Leave the device quiet for whoever opens it next.
      if (want_streaming_) switch_mode(OperatingMode::kOnRequest);
    } catch (const DeviceError&) {
      // Closing anyway.
    }
  }
  want_streaming_ = false;
  disconnect_locked_port();
}

void Lms200Driver::disconnect_locked_port() {
  stop_reader();
  link_.close();
  const std::lock_guard lock(mutex_);
  connected_ = false;
  streaming_ = false;
}

bool Lms200Driver::connected() const {
  const std::lock_guard lock(mutex_);
  return connected_;
}

void Lms200Driver::connect() {
  disconnect_locked_port();
  const unsigned power_on = baud_bits_per_second(BaudRate::k9600);
  link_.open(config_.device, power_on);
  {
    const std::lock_guard lock(mutex_);
    byte_s_ = 10.0 / power_on;
    decoder_.reset();
    inbox_.clear();
    lines_.clear();
    connected_ = true;
    disconnect_reported_ = false;
  }
  start_reader();
  try {
    configure();
    if (want_streaming_) start_streaming();
  } catch (...) {
    disconnect_locked_port();
    const std::lock_guard lock(mutex_);
    disconnect_reported_ = true;  // the caller gets this exception
    throw;
  }
  backoff_.reset();
  if (ever_connected_) {
    const std::lock_guard lock(mutex_);
    ++metrics_.reconnects;
  }
  ever_connected_ = true;
}

void Lms200Driver::start_streaming() {
  {
    const std::lock_guard lock(mutex_);
    lines_.clear();
    streaming_ = true;
    last_scan_s_ = clock_.now_s();
    assembler_.emplace(config_.variant);
  }
  try {
    switch_mode(config_.partial_scans ? OperatingMode::kContinuousPartial
                                      : OperatingMode::kContinuousAll);
  } catch (...) {
    const std::lock_guard lock(mutex_);
    streaming_ = false;
    throw;
  }
}

bool Lms200Driver::ensure_connected() {
  const std::lock_guard api(api_mutex_);
  try {
    require_connected("reconnect");
  } catch (const DeviceError&) {
    return false;
  }
  return true;
}

void Lms200Driver::require_connected(const char* what) {
  {
    const std::lock_guard lock(mutex_);
    if (connected_) return;
  }
  disconnect_locked_port();
  std::string error;
  {
    const std::lock_guard lock(mutex_);
    if (!disconnect_reported_) {
      // The first call after the loss reports it (a hardware.fault for the daemon).
      disconnect_reported_ = true;
      raise(DeviceErrorKind::kDisconnected, std::string(what) + ": " + last_error_);
    }
    error = last_error_;
  }
  const double now = clock_.now_s();
  if (!backoff_.ready(now)) {
    raise(DeviceErrorKind::kDisconnected,
          std::string(what) + ": device absent (" + error + ")" + backoff_.wait_text(now));
  }
  try {
    connect();
  } catch (const DeviceError& e) {
    backoff_.failed(clock_.now_s());
    const std::lock_guard lock(mutex_);
    ++metrics_.reconnect_failures;
    last_error_ = e.what();
    throw;
  }
}

void Lms200Driver::start_reader() {
  {
    const std::lock_guard lock(mutex_);
    reader_stop_ = false;
  }
  reader_ = std::thread([this] { read_loop(); });
}

void Lms200Driver::stop_reader() {
  {
    const std::lock_guard lock(mutex_);
    reader_stop_ = true;
  }
  if (reader_.joinable()) reader_.join();
}

void Lms200Driver::set_line_rate(unsigned bits_per_second) {
  link_.set_baud(bits_per_second);
  {
    const std::lock_guard lock(mutex_);
    byte_s_ = 10.0 / bits_per_second;
    decoder_.reset();  // a partial frame at the old rate is garbage now
    inbox_.clear();
  }
  clock_.sleep_for(kBaudSettleS);
}

// ---- Start-up ----------------------------------------------------------------------------

bool Lms200Driver::probe(unsigned bits_per_second) {
  set_line_rate(bits_per_second);
  const auto heard = [this] {
    const std::lock_guard lock(mutex_);
    const DecoderCounters& c = decoder_.counters();
    return c.telegrams + c.acks + c.naks + c.garbage_bytes + c.bad_crc + c.bad_length;
  };
  const auto probing = [this](bool on) {
    const std::lock_guard lock(mutex_);
    probing_ = on;
  };
  // A reply or a NAK proves the rate. Bytes that do not decode (a reply hit by noise,
  // or a device streaming at another rate) are worth another try; silence is not.
  for (int attempt = 0; attempt < config_.attempts; ++attempt) {
    const std::uint64_t before = heard();
    probing(true);
    try {
      transact(encode_request_type(), reply_code::kType, config_.probe_timeout_s, "probe", 1);
      probing(false);
      return true;
    } catch (const DeviceError& e) {
      probing(false);
      if (e.kind() == DeviceErrorKind::kDisconnected) throw;
      if (e.kind() == DeviceErrorKind::kFault) return true;  // NAK or 0x92: it is listening
    }
    if (heard() == before) return false;
  }
  return false;
}

void Lms200Driver::find_rate() {
  const unsigned session = baud_bits_per_second(config_.baud);
  // The last rate that worked first (the device kept power while the port was lost),
  // then the power-on rate, then the session rate, then the rest.
  const std::vector<unsigned> order{detected_baud_, 9600, session, 38400, 19200, 500000};
  std::vector<unsigned> tried;
  for (const unsigned rate : order) {
    if (rate == 0 || std::find(tried.begin(), tried.end(), rate) != tried.end()) continue;
    tried.push_back(rate);
    if (probe(rate)) {
      detected_baud_ = rate;
      return;
    }
  }
  raise(DeviceErrorKind::kTimeout,
        "no answer to a type request at 9600, 19200, 38400 or "
        "500000 Bd on " +
            config_.device);
}

void Lms200Driver::configure() {
  find_rate();
  Lms200Identity identity;
  identity.detected_baud = detected_baud_;
  // Whatever the device was doing (streaming for a previous session, setup mode): stop.
  switch_mode(OperatingMode::kOnRequest);
  const unsigned session = baud_bits_per_second(config_.baud);
  if (detected_baud_ != session) {
    const Telegram t = transact(encode_switch_baud(config_.baud), reply_code::kModeSwitch,
                                config_.mode_switch_timeout_s, "baud switch", config_.attempts);
    const Reply r = parse_reply(t);
    const auto* m = std::get_if<ModeSwitchReply>(&r);
    if (m == nullptr || !m->accepted()) {
      raise(DeviceErrorKind::kFault, "refused the switch to " + std::to_string(session) + " Bd");
    }
    bool answered = false;
    for (int i = 0; i < config_.attempts && !answered; ++i) answered = probe(session);
    if (!answered) {
      raise(DeviceErrorKind::kProtocol,
            "no answer at " + std::to_string(session) + " Bd after switching to it");
    }
    detected_baud_ = session;
  }

  {
    const Reply r = parse_reply(transact(encode_request_type(), reply_code::kType,
                                         config_.command_timeout_s, "type", config_.attempts));
    const auto* type = std::get_if<TypeReply>(&r);
    if (type == nullptr) raise(DeviceErrorKind::kProtocol, "malformed type reply (0xBA)");
    identity.type = type->type;
  }
  const StatusReply status = status_locked();
  identity.software_version = status.software_version();
  identity.status = status.status;
  if (status.status.error_class() >= 3) {
    raise(DeviceErrorKind::kFault, "status " + hex(status.status.raw) + " (error class " +
                                       std::to_string(status.status.error_class()) + ")");
  }

  {
    const Reply r = parse_reply(transact(encode_set_variant(config_.variant), reply_code::kVariant,
                                         config_.command_timeout_s, "variant", config_.attempts));
    const auto* v = std::get_if<VariantReply>(&r);
    if (v == nullptr || !v->accepted || !(v->variant == config_.variant)) {
      raise(DeviceErrorKind::kFault, "refused variant " +
                                         std::to_string(config_.variant.angle_deg) + " deg / " +
                                         std::to_string(config_.variant.step_deg()) + " deg");
    }
  }

  const Reply cr =
      parse_reply(transact(encode_read_config(), reply_code::kConfig, config_.command_timeout_s,
                           "read configuration", config_.attempts));
  const auto* config = std::get_if<ConfigReply>(&cr);
  if (config == nullptr) raise(DeviceErrorKind::kProtocol, "malformed configuration reply (0xF4)");
  ConfigBlock block = config->config;
  if (block.units() != config_.units) {
    const Reply sr =
        parse_reply(transact(encode_setup_mode(config_.password), reply_code::kModeSwitch,
                             config_.mode_switch_timeout_s, "setup mode", config_.attempts));
    const auto* s = std::get_if<ModeSwitchReply>(&sr);
    if (s == nullptr || !s->accepted()) {
      raise(DeviceErrorKind::kFault, "setup mode refused (result " +
                                         std::to_string(s != nullptr ? s->result : -1) +
                                         "; 1 = wrong password)");
    }
    block.set_units(config_.units);
    const Reply wr =
        parse_reply(transact(encode_write_config(block), reply_code::kConfigWrite,
                             config_.config_timeout_s, "write configuration", config_.attempts));
    const auto* w = std::get_if<ConfigWriteReply>(&wr);
    if (w == nullptr || !w->accepted || w->config.units() != config_.units) {
      raise(DeviceErrorKind::kFault, "configuration write (units) refused");
    }
    block = w->config;
    switch_mode(OperatingMode::kOnRequest);  // leave setup mode
  }
  identity.config = block;
  const std::lock_guard lock(mutex_);
  identity_ = std::move(identity);
  assembler_.emplace(config_.variant);
}

// ---- Commands ----------------------------------------------------------------------------

Telegram Lms200Driver::transact(const std::vector<std::uint8_t>& request, std::uint8_t reply_code,
                                double timeout_s, const char* what, int attempts) {
  bool refused = false;
  for (int attempt = 0; attempt < attempts; ++attempt) {
    {
      std::lock_guard lock(mutex_);
      if (!connected_) {
        disconnect_reported_ = true;
        raise(DeviceErrorKind::kDisconnected, std::string(what) + ": " + last_error_);
      }
      inbox_.clear();
      ++metrics_.commands;
      if (attempt > 0) ++metrics_.retries;
    }
    try {
      link_.write(request);
    } catch (const DeviceError& e) {
      const std::lock_guard lock(mutex_);
      connected_ = false;
      disconnect_reported_ = true;  // thrown now
      last_error_ = e.what();
      ++metrics_.disconnects;
      throw;
    }
    const auto deadline = SteadyTime::now() + std::chrono::duration_cast<SteadyTime::duration>(
                                                  std::chrono::duration<double>(timeout_s));
    std::unique_lock lock(mutex_);
    bool nak = false;
    const auto damaged = [this] {
      return decoder_.counters().bad_crc + decoder_.counters().bad_length;
    };
    const std::uint64_t damaged_before = damaged();
    for (;;) {
      while (!inbox_.empty() && !nak) {
        DecoderEvent e = std::move(inbox_.front());
        inbox_.pop_front();
        if (e.kind == DecoderEvent::Kind::kNakByte) {
          ++metrics_.naks;
          nak = true;
        } else if (e.kind == DecoderEvent::Kind::kTelegram) {
          const std::uint8_t code = e.telegram.command();
          if (code == reply_code) return std::move(e.telegram);
          if (code == reply_code::kIncorrectCommand) {
            ++metrics_.incorrect_commands;
            lock.unlock();
            raise(DeviceErrorKind::kFault,
                  std::string(what) + ": device answered 0x92 (incorrect command)");
          }
          ++metrics_.unexpected_telegrams;
        }
        // An ACK only says a reply follows.
      }
      if (nak) break;
      if (!connected_) {
        disconnect_reported_ = true;
        lock.unlock();
        raise(DeviceErrorKind::kDisconnected, std::string(what) + ": " + last_error_);
      }
      // A damaged frame while nothing else streams was the reply: once the line is
      // quiet (the rest of it has passed), ask again rather than wait out the timeout.
      // Every command here may be repeated; a reset's device is deaf while it reboots.
      // Quiet: 50 byte times, at least 20 ms (longer than a thread of the other side
      // is likely to stall mid-telegram). The decoder then drops any partial frame, so
      // leftovers of the damaged reply cannot count against the next attempt.
      const double quiet_s = std::max(0.02, 50.0 * byte_s_);
      if (!streaming_ && damaged() != damaged_before && inbox_.empty() &&
          clock_.now_s() - last_rx_s_ > quiet_s) {
        ++metrics_.damaged_replies;
        decoder_.reset();
        break;
      }
      const auto wake = std::min(deadline, SteadyTime::now() + std::chrono::milliseconds(5));
      if (cv_.wait_until(lock, wake) == std::cv_status::timeout && inbox_.empty() &&
          SteadyTime::now() >= deadline) {
        ++(probing_ ? metrics_.probe_misses : metrics_.command_timeouts);
        break;
      }
    }
    refused = refused || nak;
  }
  char text[96];
  std::snprintf(text, sizeof text, ": no reply %s within %.1f s in %d attempt(s)",
                hex(reply_code).c_str(), timeout_s, attempts);
  raise(refused ? DeviceErrorKind::kFault : DeviceErrorKind::kTimeout,
        std::string(what) + text + (refused ? " (NAK)" : ""));
}

void Lms200Driver::switch_mode(OperatingMode mode) {
  const Reply r =
      parse_reply(transact(encode_operating_mode(mode), reply_code::kModeSwitch,
                           config_.mode_switch_timeout_s, "mode switch", config_.attempts));
  const auto* m = std::get_if<ModeSwitchReply>(&r);
  if (m == nullptr || !m->accepted()) {
    raise(DeviceErrorKind::kFault, "refused operating mode " +
                                       hex(static_cast<std::uint8_t>(mode)) + " (result " +
                                       std::to_string(m != nullptr ? m->result : -1) + ")");
  }
}

StatusReply Lms200Driver::status_locked() {
  const Reply r = parse_reply(transact(encode_request_status(), reply_code::kStatus,
                                       config_.command_timeout_s, "status", config_.attempts));
  if (const auto* s = std::get_if<StatusReply>(&r)) return *s;
  raise(DeviceErrorKind::kProtocol, "malformed status reply (0xB1)");
}

StatusReply Lms200Driver::request_status() {
  const std::lock_guard api(api_mutex_);
  require_connected("status");
  return status_locked();
}

LaserLine Lms200Driver::single_scan() {
  const std::lock_guard api(api_mutex_);
  require_connected("single scan");
  if (want_streaming_) raise(DeviceErrorKind::kFault, "single scan while streaming (stop() first)");
  for (int attempt = 0; attempt < config_.attempts; ++attempt) {
    const Telegram t = transact(encode_single_scan(), reply_code::kScan, config_.command_timeout_s,
                                "single scan", config_.attempts);
    const double arrival = clock_.now_s();
    const Reply r = parse_reply(t);
    const auto* scan = std::get_if<ScanReply>(&r);
    const std::lock_guard lock(mutex_);
    if (scan != nullptr && scan->values.size() == config_.variant.beam_count() &&
        scan->units == config_.units && scan->status.error_class() < 3) {
      const double tx_s = static_cast<double>(t.payload.size() + kFrameOverhead) * byte_s_;
      return lms200_laser_line(scan->values, scan->units, config_.variant,
                               arrival - tx_s - config_.output_latency_s, &metrics_.ranges_clipped);
    }
    ++metrics_.scans_rejected;
  }
  raise(DeviceErrorKind::kProtocol, "single scan: no scan with the configured variant and units");
}

void Lms200Driver::reset() {
  const std::lock_guard api(api_mutex_);
  require_connected("reset");
  {
    const std::lock_guard lock(mutex_);
    streaming_ = false;
  }
  transact(encode_reset(), reply_code::kReset, config_.command_timeout_s, "reset",
           config_.attempts);
  // The power-on telegram comes at 9600 Bd, whatever the session rate was.
  set_line_rate(baud_bits_per_second(BaudRate::k9600));
  detected_baud_ = baud_bits_per_second(BaudRate::k9600);
  const auto deadline =
      SteadyTime::now() + std::chrono::duration_cast<SteadyTime::duration>(
                              std::chrono::duration<double>(config_.reset_timeout_s));
  {
    std::unique_lock lock(mutex_);
    bool powered_on = false;
    while (!powered_on) {
      while (!inbox_.empty() && !powered_on) {
        powered_on = inbox_.front().kind == DecoderEvent::Kind::kTelegram &&
                     inbox_.front().telegram.command() == reply_code::kPowerOn;
        inbox_.pop_front();
      }
      if (powered_on) break;
      if (!connected_) {
        disconnect_reported_ = true;
        lock.unlock();
        raise(DeviceErrorKind::kDisconnected, "reset: " + last_error_);
      }
      if (cv_.wait_until(lock, deadline) == std::cv_status::timeout && inbox_.empty()) {
        lock.unlock();
        raise(DeviceErrorKind::kTimeout, "reset: no power-on telegram (0x90) at 9600 Bd");
      }
    }
  }
  configure();
  if (want_streaming_) start_streaming();
}

// ---- Streaming ---------------------------------------------------------------------------

void Lms200Driver::start() {
  const std::lock_guard api(api_mutex_);
  require_connected("start");
  start_streaming();
  want_streaming_ = true;
}

void Lms200Driver::stop() {
  const std::lock_guard api(api_mutex_);
  const bool was = want_streaming_;
  want_streaming_ = false;
  const auto drop = [this] {
    const std::lock_guard lock(mutex_);
    streaming_ = false;
    lines_.clear();
  };
  if (!was || !connected()) {
    // Nothing streams, or the device is gone (it comes back on request after reopening).
    drop();
    return;
  }
  try {
    switch_mode(OperatingMode::kOnRequest);  // scans keep arriving until its 0xA0
  } catch (...) {
    drop();
    throw;
  }
  drop();
}

LaserLine Lms200Driver::read_line(double timeout_s) {
  const std::lock_guard api(api_mutex_);
  {
    // Lines that arrived before a loss are good measurements: hand them out first.
    const std::lock_guard lock(mutex_);
    if (!lines_.empty()) {
      LaserLine line = std::move(lines_.front());
      lines_.pop_front();
      return line;
    }
  }
  require_connected("read line");
  if (!want_streaming_)
    raise(DeviceErrorKind::kTimeout, "read line: not streaming (start() first)");
  bool stalled = false;
  {
    const std::lock_guard lock(mutex_);
    stalled = clock_.now_s() - last_scan_s_ > config_.stall_timeout_s;
  }
  if (stalled) {
    // No scan for a while although the device is there: it may have rebooted (9600 Bd,
    // values on request) or dropped out of its mode. Bring it back.
    {
      const std::lock_guard lock(mutex_);
      ++metrics_.revivals;
      streaming_ = false;
    }
    configure();
    start_streaming();
  }
  const auto deadline = SteadyTime::now() + std::chrono::duration_cast<SteadyTime::duration>(
                                                std::chrono::duration<double>(timeout_s));
  std::unique_lock lock(mutex_);
  cv_.wait_until(lock, deadline, [this] { return !lines_.empty() || !connected_; });
  if (!lines_.empty()) {
    LaserLine line = std::move(lines_.front());
    lines_.pop_front();
    return line;
  }
  if (!connected_) {
    disconnect_reported_ = true;
    raise(DeviceErrorKind::kDisconnected, "read line: " + last_error_);
  }
  ++metrics_.line_timeouts;
  char text[160];
  std::snprintf(text, sizeof text,
                "read line: no scan within %.2f s (so far %llu scans rejected, %llu bad CRC, "
                "%llu garbage bytes)",
                timeout_s, static_cast<unsigned long long>(metrics_.scans_rejected),
                static_cast<unsigned long long>(decoder_.counters().bad_crc),
                static_cast<unsigned long long>(decoder_.counters().garbage_bytes));
  raise(DeviceErrorKind::kTimeout, text);
}

// ---- Reader thread -----------------------------------------------------------------------

void Lms200Driver::read_loop() {
  std::vector<std::uint8_t> bytes;
  std::vector<DecoderEvent> events;
  for (;;) {
    {
      const std::lock_guard lock(mutex_);
      if (reader_stop_) return;
    }
    bytes.clear();
    // Short polls so that stop_reader() is prompt.
    const SerialLink::ReadStatus status = link_.read(bytes, 0.02);
    const double now = clock_.now_s();
    if (status == SerialLink::ReadStatus::kTimeout) continue;
    const std::lock_guard lock(mutex_);
    if (status == SerialLink::ReadStatus::kHangUp) {
      if (connected_) {
        connected_ = false;
        disconnect_reported_ = false;
        ++metrics_.disconnects;
        last_error_ = "device went away (hang-up on " + config_.device + ")";
      }
      cv_.notify_all();
      return;
    }
    last_rx_s_ = now;
    // Every byte of the chunk was on the line before `now`; the last one just now. A
    // telegram ending at chunk byte i began (size - 1 - i + length - 1) byte times ago.
    const double byte_s = byte_s_;
    for (std::size_t i = 0; i < bytes.size(); ++i) {
      events.clear();
      decoder_.feed(std::span(&bytes[i], 1), events);
      for (DecoderEvent& e : events) {
        if (e.kind == DecoderEvent::Kind::kTelegram) {
          const auto length = static_cast<double>(e.telegram.payload.size() + kFrameOverhead);
          const double first =
              now - (static_cast<double>(bytes.size() - 1 - i) + length - 1.0) * byte_s;
          route(e.telegram, first);
        } else {
          if (inbox_.size() >= kMaxInbox) inbox_.pop_front();
          inbox_.push_back({e.kind, {}});
        }
      }
    }
    cv_.notify_all();
  }
}

void Lms200Driver::route(const Telegram& telegram, double first_byte_s) {
  if (telegram.command() == reply_code::kScan && streaming_) {
    ++metrics_.scans;
    last_scan_s_ = first_byte_s;
    const Reply r = parse_reply(telegram);
    if (const auto* scan = std::get_if<ScanReply>(&r)) {
      handle_scan(*scan, first_byte_s);
    } else {
      ++metrics_.scans_rejected;  // MalformedReply: count and length disagree
    }
    return;
  }
  if (inbox_.size() >= kMaxInbox) inbox_.pop_front();
  inbox_.push_back({DecoderEvent::Kind::kTelegram, telegram});
}

void Lms200Driver::handle_scan(const ScanReply& scan, double first_byte_s) {
  const double period = 1.0 / kRevolutionHz;
  if (scan.units != config_.units || scan.status.error_class() >= 3) {
    ++metrics_.scans_rejected;
    return;
  }
  std::optional<LaserLine> line;
  if (config_.partial_scans) {
    const std::uint64_t dropped_before = assembler_->dropped_partials();
    const std::optional<AssembledScan> full = assembler_->add(scan, first_byte_s);
    metrics_.partials_dropped += assembler_->dropped_partials() - dropped_before;
    if (!full) return;
    // Four consecutive revolutions span 3 periods. Partials of different cycles that
    // still pass the assembler (each index once, 0 first) span at least 7: the skipped
    // revolutions of a whole cycle lie between them. Cut in the middle, so arrival
    // jitter of up to 2 periods either way is tolerated.
    if (full->last_stamp_s - full->first_stamp_s > 5.0 * period) {
      ++metrics_.scans_rejected;
      return;
    }
    line = lms200_laser_line(
        full->values, full->units, config_.variant,
        0.5 * (full->first_stamp_s + full->last_stamp_s) - config_.output_latency_s,
        &metrics_.ranges_clipped);
  } else {
    if (scan.values.size() != config_.variant.beam_count() || scan.partial_index() != 0) {
      ++metrics_.scans_rejected;
      return;
    }
    // The scan interlaces `revolutions` turns of the mirror ending before its output;
    // its middle is half of the turns between the first and the last earlier.
    const double middle = 0.5 * static_cast<double>(revolutions(config_.variant) - 1) * period;
    line = lms200_laser_line(scan.values, scan.units, config_.variant,
                             first_byte_s - config_.output_latency_s - middle,
                             &metrics_.ranges_clipped);
  }
  ++metrics_.lines;
  if (lines_.size() >= config_.max_queued_lines) {
    lines_.pop_front();
    ++metrics_.lines_dropped;
  }
  lines_.push_back(std::move(*line));
}

// ---- Queries -----------------------------------------------------------------------------

double Lms200Driver::mirror_line_rate_hz() const {
  return kRevolutionHz / revolutions(config_.variant);
}

LaserScannerInfo Lms200Driver::info() const {
  LaserScannerInfo info;
  {
    const std::lock_guard lock(mutex_);
    info.model = identity_.type.empty() ? "SICK LMS 200" : "SICK " + identity_.type;
  }
  info.first_angle_deg = config_.variant.first_beam_deg() - 90.0;
  info.step_deg = config_.variant.step_deg();
  info.beams = static_cast<int>(config_.variant.beam_count());
  // The mirror's rate, or less when the line cannot carry it.
  const double bytes_per_line =
      config_.partial_scans
          ? 4.0 * (2.0 * static_cast<double>(config_.variant.angle_deg) + 10.0) + 2.0
          : 2.0 * static_cast<double>(config_.variant.beam_count()) + 10.0;
  const double line_capacity = baud_bits_per_second(config_.baud) / 10.0 / bytes_per_line;
  info.line_rate_hz = std::min(mirror_line_rate_hz(), line_capacity);
  info.max_range_m = config_.units == Units::kMillimetres ? (kFirstSpecialCode - 1) / 1000.0
                                                          : kMaxLineRangeMm / 1000.0;
  return info;
}

Lms200Identity Lms200Driver::identity() const {
  const std::lock_guard lock(mutex_);
  return identity_;
}

Lms200Metrics Lms200Driver::metrics() const {
  const std::lock_guard lock(mutex_);
  Lms200Metrics m = metrics_;
  m.decoder = decoder_.counters();
  return m;
}

}  // namespace patrol::drivers
