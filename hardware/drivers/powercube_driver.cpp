#include "hardware/drivers/powercube_driver.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "hardware/devices/device_error.hpp"

namespace patrol::drivers {

namespace pc = patrol::powercube;

namespace {

constexpr const char* kDevice = "PowerCube";
constexpr double kRadPerDeg = std::numbers::pi / 180.0;

[[noreturn]] void raise(DeviceErrorKind kind, const std::string& message) {
  throw DeviceError(kind, kDevice, message);
}

// State bits (docs/protocols.md: the short state byte; unverified in the 32-bit state).
constexpr std::uint32_t kError = 0x01;
constexpr std::uint32_t kLimits = 0x04 | 0x08;
constexpr std::uint32_t kMotion = 0x10;

}  // namespace

PowerCubeDriver::PowerCubeDriver(PowerCubeConfig config, Clock& clock)
    : config_(std::move(config)),
      clock_(clock),
      link_(kDevice),
      link_state_(kDevice, config_.reconnect_initial_s, config_.reconnect_max_s) {
  if (std::abs(config_.pan_sign) != 1 || std::abs(config_.tilt_sign) != 1) {
    throw std::invalid_argument("PowerCube: axis signs must be +1 or -1");
  }
  for (const int id : {config_.pan_id, config_.tilt_id}) {
    if (id < 0 || id > pc::kMaxModuleId) {
      throw std::invalid_argument("PowerCube: module ids are 0..31, not " + std::to_string(id));
    }
  }
  if (config_.pan_id == config_.tilt_id) {
    throw std::invalid_argument("PowerCube: pan and tilt need different module ids");
  }
  if (config_.attempts < 1) throw std::invalid_argument("PowerCube: attempts must be >= 1");
  if (!(config_.max_speed_deg_s > 0.0)) {
    throw std::invalid_argument("PowerCube: max_speed_deg_s must be positive");
  }
  pan_ = {config_.pan_id, config_.pan_sign, 0.0, 0.0};
  tilt_ = {config_.tilt_id, config_.tilt_sign, 0.0, 0.0};
}

PowerCubeDriver::~PowerCubeDriver() { close(); }

// ---- Connection --------------------------------------------------------------------------

void PowerCubeDriver::open() { connect(); }

void PowerCubeDriver::close() {
  link_.close();
  link_state_.closed();
}

void PowerCubeDriver::drop_connection(const std::string& why) {
  link_.close();
  link_state_.lost(why);
}

void PowerCubeDriver::connect() {
  link_.close();
  link_.open(config_.device, config_.baud);
  decoder_.reset();
  link_.discard_input();
  link_state_.opening();
  try {
    for (Axis* a : {&pan_, &tilt_}) {
      transact(pc::reset(a->id), std::nullopt);  // clears an error state
      const double lo = read_float(*a, pc::kParamMinPosition) / kRadPerDeg;
      const double hi = read_float(*a, pc::kParamMaxPosition) / kRadPerDeg;
      if (!(lo < hi)) raise(DeviceErrorKind::kProtocol, "implausible soft limits");
      a->min_deg = a->sign > 0 ? lo : -hi;
      a->max_deg = a->sign > 0 ? hi : -lo;
      transact(pc::set_parameter(a->id, pc::kParamMaxVelocity,
                                 static_cast<float>(config_.max_speed_deg_s * kRadPerDeg)),
               pc::kParamMaxVelocity);
    }
  } catch (...) {
    link_.close();
    link_state_.open_failed();
    throw;
  }
  link_state_.opened();
}

void PowerCubeDriver::require_connected(const char* what) {
  link_state_.require(what, clock_, [this] { connect(); });
}

bool PowerCubeDriver::ensure_connected() {
  if (link_state_.connected()) {
    std::vector<std::uint8_t> bytes;  // stray bytes answer nothing: dropped
    if (link_.drain(bytes) == SerialLink::ReadStatus::kHangUp) {
      drop_connection("unit went away (hang-up on " + config_.device + ")");
      return false;
    }
    return true;
  }
  return link_state_.ensure(clock_, [this] { connect(); });
}

// ---- Exchanges ---------------------------------------------------------------------------

pc::Message PowerCubeDriver::transact(const pc::Message& request,
                                      std::optional<std::uint8_t> parameter, double* sent_s) {
  const std::vector<std::uint8_t> bytes = pc::encode(request);
  const std::uint8_t command = request.data[0];
  for (int attempt = 0; attempt < config_.attempts; ++attempt) {
    if (attempt > 0) ++metrics_.retries;
    ++metrics_.requests;
    try {
      link_.write(bytes);
    } catch (const DeviceError& e) {
      drop_connection(e.what());
      throw;
    }
    const double written = clock_.now_s();
    if (sent_s != nullptr) *sent_s = written;
    const double deadline = written + config_.command_timeout_s;
    std::vector<std::uint8_t> in;
    std::vector<pc::DecodedFrame> frames;
    for (;;) {
      const double left = deadline - clock_.now_s();
      if (left <= 0.0) break;
      in.clear();
      const SerialLink::ReadStatus status = link_.read(in, left);
      if (status == SerialLink::ReadStatus::kHangUp) {
        drop_connection("unit went away (hang-up on " + config_.device + ")");
        raise(DeviceErrorKind::kDisconnected, link_state_.last_error());
      }
      if (status != SerialLink::ReadStatus::kData) continue;
      frames.clear();
      decoder_.feed(in, frames);
      for (const pc::DecodedFrame& f : frames) {
        if (!f.checksum_ok && config_.require_checksum) continue;  // counted by the decoder
        if (pc::is_reply_to(f.message, request.module_id, command, parameter)) return f.message;
        ++metrics_.unexpected;  // a late reply to an earlier attempt, or noise that parsed
      }
    }
    ++metrics_.timeouts;
  }
  raise(DeviceErrorKind::kTimeout, "module " + std::to_string(request.module_id) +
                                       ": no reply to command " + std::to_string(command) +
                                       " after " + std::to_string(config_.attempts) + " attempts");
}

double PowerCubeDriver::read_float(const Axis& axis, std::uint8_t parameter, double* sampled_s) {
  double sent = 0.0;
  const pc::Message reply = transact(pc::get_parameter(axis.id, parameter), parameter, &sent);
  const std::optional<float> v = pc::float_reply(reply, axis.id, parameter);
  if (!v || !std::isfinite(*v)) {
    raise(DeviceErrorKind::kProtocol, "module " + std::to_string(axis.id) + ": parameter " +
                                          std::to_string(parameter) + " reply is not a float");
  }
  // The module samples once the query has arrived: its 7 bytes at the line rate.
  if (sampled_s != nullptr) *sampled_s = sent + 7.0 * link_.byte_time_s();
  return static_cast<double>(*v);
}

std::uint32_t PowerCubeDriver::read_state(const Axis& axis) {
  const pc::Message reply = transact(pc::get_parameter(axis.id, pc::kParamState), pc::kParamState);
  const std::optional<std::uint32_t> v = pc::u32_reply(reply, axis.id, pc::kParamState);
  if (!v) raise(DeviceErrorKind::kProtocol, "state reply too short");
  return *v;
}

// ---- PanTilt -----------------------------------------------------------------------------

PanTiltLimits PowerCubeDriver::limits() const {
  PanTiltLimits l;
  l.pan_min_deg = pan_.min_deg;
  l.pan_max_deg = pan_.max_deg;
  l.tilt_min_deg = tilt_.min_deg;
  l.tilt_max_deg = tilt_.max_deg;
  l.max_pan_speed_deg_s = config_.max_speed_deg_s;
  l.max_tilt_speed_deg_s = config_.max_speed_deg_s;
  return l;
}

void PowerCubeDriver::set_speed(double pan_deg_s, double tilt_deg_s) {
  require_connected("set_speed");
  if (!(pan_deg_s > 0.0) || !(tilt_deg_s > 0.0)) {
    throw std::invalid_argument("PowerCube: speeds must be positive");
  }
  for (auto [a, v] : {std::pair{&pan_, pan_deg_s}, std::pair{&tilt_, tilt_deg_s}}) {
    const double deg_s = std::min(v, config_.max_speed_deg_s);
    transact(
        pc::set_parameter(a->id, pc::kParamMaxVelocity, static_cast<float>(deg_s * kRadPerDeg)),
        pc::kParamMaxVelocity);
  }
}

void PowerCubeDriver::move_to(double pan_deg, double tilt_deg) {
  require_connected("move_to");
  if (pan_deg < pan_.min_deg || pan_deg > pan_.max_deg || tilt_deg < tilt_.min_deg ||
      tilt_deg > tilt_.max_deg) {
    throw std::invalid_argument("PowerCube: (" + std::to_string(pan_deg) + ", " +
                                std::to_string(tilt_deg) + ") deg is outside the soft limits");
  }
  for (auto [a, deg] : {std::pair{&pan_, pan_deg}, std::pair{&tilt_, tilt_deg}}) {
    transact(pc::move_ramp(a->id, static_cast<float>(a->sign * deg * kRadPerDeg)), pc::kMotionRamp);
  }
}

bool PowerCubeDriver::moving() {
  require_connected("moving");
  return ((read_state(pan_) | read_state(tilt_)) & kMotion) != 0;
}

void PowerCubeDriver::wait(double timeout_s) {
  require_connected("wait");
  const double deadline = clock_.now_s() + timeout_s;
  for (;;) {
    const std::uint32_t p = read_state(pan_);
    const std::uint32_t t = read_state(tilt_);
    if (((p | t) & kError) != 0) raise(DeviceErrorKind::kFault, "a module reports an error");
    if (((p | t) & kMotion) == 0) {
      if (((p | t) & kLimits) != 0) {
        ++metrics_.limit_hits;
        raise(DeviceErrorKind::kFault, "move stopped at a soft limit");
      }
      return;
    }
    if (clock_.now_s() >= deadline) raise(DeviceErrorKind::kTimeout, "move still in progress");
    clock_.sleep_for(config_.poll_period_s);
  }
}

PanTiltSample PowerCubeDriver::position() {
  require_connected("position");
  PanTiltSample s;
  s.pan_deg = pan_.sign * read_float(pan_, pc::kParamPosition) / kRadPerDeg;
  // The tilt is read last and gives the stamp: a sweep moves the tilt, not the pan.
  s.tilt_deg = tilt_.sign * read_float(tilt_, pc::kParamPosition, &s.stamp_s) / kRadPerDeg;
  return s;
}

void PowerCubeDriver::halt() {
  require_connected("halt");
  for (const Axis* a : {&pan_, &tilt_}) transact(pc::halt(a->id), std::nullopt);
}

PowerCubeMetrics PowerCubeDriver::metrics() const {
  PowerCubeMetrics m = metrics_;
  m.decoder = decoder_.counters();
  m.disconnects = link_state_.disconnects();
  m.reconnects = link_state_.reconnects();
  m.reconnect_failures = link_state_.reconnect_failures();
  return m;
}

}  // namespace patrol::drivers
