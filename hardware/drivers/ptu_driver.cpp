#include "hardware/drivers/ptu_driver.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "hardware/devices/device_error.hpp"

namespace patrol::drivers {

using ptu::Axis;
using ptu::PtuReply;

namespace {

constexpr const char* kDevice = "pan-tilt";
/// After the last answer of a resynchronisation, input is drained until the line has
/// been quiet this long (late answers of earlier probes), s.
constexpr double kQuietS = 0.05;

[[noreturn]] void raise(DeviceErrorKind kind, const std::string& message) {
  throw DeviceError(kind, kDevice, message);
}

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return s;
}

/// The value of a terse answer that is exactly one number ("* -1234"), nothing else:
/// the protocol has no checksum, so a reply with anything extra is not trusted.
template <typename T>
std::optional<T> exact(const PtuReply& r) {
  if (r.kind != PtuReply::Kind::kSuccess) return std::nullopt;
  const std::string_view text = trimmed(r.text);
  if (text.empty()) return std::nullopt;
  T value{};
  const char* begin = text.data() + (text.front() == '+' ? 1 : 0);
  const auto [end, ec] = std::from_chars(begin, text.data() + text.size(), value);
  if (ec != std::errc{} || end != text.data() + text.size()) return std::nullopt;
  return value;
}

bool plain_success(const PtuReply& r) {
  return r.kind == PtuReply::Kind::kSuccess && trimmed(r.text).empty();
}

const char* axis_name(Axis axis) { return axis == Axis::kPan ? "pan" : "tilt"; }

}  // namespace

PtuDriver::PtuDriver(PtuConfig config, Clock& clock)
    : config_(std::move(config)),
      clock_(clock),
      link_(kDevice),
      link_state_(kDevice, config_.reconnect_initial_s, config_.reconnect_max_s) {
  if (std::abs(config_.pan_sign) != 1 || std::abs(config_.tilt_sign) != 1) {
    throw std::invalid_argument("pan-tilt: axis signs must be +1 or -1");
  }
  if (config_.attempts < 1) throw std::invalid_argument("pan-tilt: attempts must be at least 1");
  if (!(config_.max_speed_deg_s > 0.0)) {
    throw std::invalid_argument("pan-tilt: max_speed_deg_s must be positive");
  }
}

PtuDriver::~PtuDriver() { close(); }

// ---- Connection --------------------------------------------------------------------------

void PtuDriver::open() { connect(); }

void PtuDriver::close() {
  link_.close();
  link_state_.closed();
}

void PtuDriver::drop_connection(const std::string& why) {
  link_.close();
  link_state_.lost(why);
}

void PtuDriver::connect() {
  link_.close();
  link_.open(config_.device, config_.baud);
  parser_.reset();
  pending_.clear();
  link_state_.opening();
  needs_resync_ = true;  // whatever the unit said before (a banner after power-on) goes
  pan_ = tilt_ = {};
  last_read_.reset();
  at_rest_ = false;
  limit_hit_.reset();
  try {
    for (const std::string& c : ptu::startup_commands()) command({c}, "start-up", plain_success);
    if (config_.reset_on_open) {
      command({ptu::format_reset()}, "reset", plain_success, config_.reset_timeout_s);
    }
    for (const Axis axis : {Axis::kPan, Axis::kTilt}) {
      ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
      const auto replies = command({ptu::format_resolution_query(axis), ptu::format_min_query(axis),
                                    ptu::format_max_query(axis), ptu::format_speed_query(axis)},
                                   "calibration", [](const PtuReply&) { return true; });
      const auto res = exact<double>(replies[0]);
      const auto lo = exact<std::int32_t>(replies[1]);
      const auto hi = exact<std::int32_t>(replies[2]);
      const auto speed = exact<std::int32_t>(replies[3]);
      if (!res || !(*res > 0.0) || !lo || !hi || *lo >= *hi || !speed || *speed <= 0) {
        raise(DeviceErrorKind::kProtocol,
              std::string("implausible ") + axis_name(axis) + " resolution, limits or speed");
      }
      cal = {*res, *lo, *hi};
      (axis == Axis::kPan ? pan_speed_ : tilt_speed_) = *speed;
    }
    if (config_.acceleration_deg_s2 > 0.0) {
      command({ptu::format_acceleration_deg(Axis::kPan, config_.acceleration_deg_s2, pan_),
               ptu::format_acceleration_deg(Axis::kTilt, config_.acceleration_deg_s2, tilt_)},
              "acceleration", plain_success);
    }
    hold_targets();
  } catch (...) {
    link_.close();
    link_state_.open_failed();
    throw;
  }
  link_state_.opened();
}

void PtuDriver::require_connected(const char* what) {
  link_state_.require(what, clock_, [this] { connect(); });
}

bool PtuDriver::ensure_connected() {
  if (link_state_.connected()) {
    // Idle: bytes that came meanwhile (a late limit hit) are kept for the next command.
    std::vector<std::uint8_t> bytes;
    if (link_.drain(bytes) == SerialLink::ReadStatus::kHangUp) {
      drop_connection("unit went away (hang-up on " + config_.device + ")");
      return false;
    }
    parser_.feed(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                 pending_);
    return true;
  }
  return link_state_.ensure(clock_, [this] { connect(); });
}

// ---- Exchanges ---------------------------------------------------------------------------

std::optional<PtuReply> PtuDriver::next_reply(double deadline_s) {
  std::vector<std::uint8_t> bytes;
  while (pending_.empty()) {
    const double left = deadline_s - clock_.now_s();
    if (left <= 0.0) return std::nullopt;
    bytes.clear();
    const SerialLink::ReadStatus status = link_.read(bytes, left);
    if (status == SerialLink::ReadStatus::kHangUp) {
      drop_connection("unit went away (hang-up on " + config_.device + ")");
      raise(DeviceErrorKind::kDisconnected, link_state_.last_error());
    }
    if (status == SerialLink::ReadStatus::kData) {
      parser_.feed(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                   pending_);
    }
  }
  PtuReply r = std::move(pending_.front());
  pending_.erase(pending_.begin());
  return r;
}

void PtuDriver::resync() {
  ++metrics_.resyncs;
  pending_.clear();
  parser_.reset();
  link_.discard_input();
  const auto note = [this](const PtuReply& r) {
    if (r.kind == PtuReply::Kind::kLimitHit) {
      ++metrics_.limit_hits;
      limit_hit_ = r.axis;
    } else if (r.kind == PtuReply::Kind::kError) {
      ++metrics_.refusals;
    }
  };
  if (pan_.arcsec_per_step > 0.0) {
    // Ask a question whose answer is known; everything before that answer is the late
    // reply of something that timed out. The start-up modes go first, in case the unit
    // rebooted (echo and verbose feedback again).
    std::string probe;
    for (const std::string& c : ptu::startup_commands()) probe += c;
    probe += ptu::format_resolution_query(Axis::kPan);
    bool synced = false;
    for (int attempt = 0; attempt < config_.attempts && !synced; ++attempt) {
      try {
        link_.write(probe);
      } catch (const DeviceError& e) {
        drop_connection(e.what());
        throw;
      }
      const double deadline = clock_.now_s() + config_.command_timeout_s;
      bool refused = false;
      for (;;) {
        // After a refusal (perhaps of the probe itself) a quiet line means: ask again.
        const double until = refused ? std::min(deadline, clock_.now_s() + kQuietS) : deadline;
        const std::optional<PtuReply> r = next_reply(until);
        if (!r) break;
        const auto value = exact<double>(*r);
        if (value && std::abs(*value - pan_.arcsec_per_step) < 1e-3) {
          synced = true;
          break;
        }
        note(*r);
        refused = refused || r->kind == PtuReply::Kind::kError;
      }
    }
    if (!synced) {
      ++metrics_.timeouts;
      raise(DeviceErrorKind::kTimeout, "no answer while resynchronising");
    }
  }
  // Drain until quiet: answers to earlier probes, a banner, echo.
  for (;;) {
    const std::optional<PtuReply> r = next_reply(clock_.now_s() + kQuietS);
    if (!r) break;
    note(*r);
  }
  needs_resync_ = false;
}

std::vector<PtuReply> PtuDriver::exchange(const std::vector<std::string>& commands,
                                          double timeout_s) {
  if (needs_resync_) resync();
  std::string text;
  for (const std::string& c : commands) text += c;
  try {
    link_.write(text);
  } catch (const DeviceError& e) {
    drop_connection(e.what());
    throw;
  }
  ++metrics_.commands;
  const double deadline = clock_.now_s() + timeout_s;
  std::vector<PtuReply> replies;
  while (replies.size() < commands.size()) {
    std::optional<PtuReply> r = next_reply(deadline);
    if (!r) {
      ++metrics_.timeouts;
      needs_resync_ = true;
      raise(DeviceErrorKind::kTimeout, "no reply to '" + std::string(trimmed(text)) + "'");
    }
    if (r->kind == PtuReply::Kind::kLimitHit) {
      // Unsolicited: a limit switch stopped an axis. Not the reply to anything.
      ++metrics_.limit_hits;
      limit_hit_ = r->axis;
      continue;
    }
    if (r->kind == PtuReply::Kind::kUnparsed) {
      // A reply whose marker was garbled, or noise: the count of replies is unknown now.
      ++metrics_.garbled;
      needs_resync_ = true;
      raise(DeviceErrorKind::kProtocol, "garbled reply to '" + std::string(trimmed(text)) + "'");
    }
    replies.push_back(std::move(*r));
  }
  return replies;
}

std::vector<PtuReply> PtuDriver::command(const std::vector<std::string>& commands, const char* what,
                                         const std::function<bool(const PtuReply&)>& accept,
                                         double timeout_s) {
  const double timeout = timeout_s > 0.0 ? timeout_s : config_.command_timeout_s;
  DeviceErrorKind failure = DeviceErrorKind::kTimeout;
  std::string detail;
  std::vector<std::optional<PtuReply>> done(commands.size());
  for (int attempt = 0; attempt < config_.attempts; ++attempt) {
    if (attempt > 0) ++metrics_.retries;
    // Only the commands not answered well yet are sent again.
    std::vector<std::size_t> open;
    std::vector<std::string> subset;
    for (std::size_t i = 0; i < commands.size(); ++i) {
      if (!done[i]) {
        open.push_back(i);
        subset.push_back(commands[i]);
      }
    }
    std::vector<PtuReply> replies;
    try {
      replies = exchange(subset, timeout);
    } catch (const DeviceError& e) {
      if (e.kind() == DeviceErrorKind::kDisconnected) throw;
      failure = e.kind();
      detail = e.what();
      continue;
    }
    bool all = true;
    for (std::size_t j = 0; j < open.size(); ++j) {
      PtuReply& r = replies[j];
      if (r.kind == PtuReply::Kind::kError) {
        ++metrics_.refusals;
        failure = DeviceErrorKind::kFault;
        detail = "unit refused '" + std::string(trimmed(subset[j])) + "': '" + r.text + "'";
        all = false;
      } else if (!accept(r)) {
        ++metrics_.garbled;
        failure = DeviceErrorKind::kProtocol;
        detail = "unexpected reply '* " + r.text + "' to '" + std::string(trimmed(subset[j])) + "'";
        needs_resync_ = true;
        all = false;
      } else {
        done[open[j]] = std::move(r);
      }
    }
    if (all) {
      std::vector<PtuReply> out;
      out.reserve(done.size());
      for (auto& d : done) out.push_back(std::move(*d));
      return out;
    }
  }
  raise(failure,
        std::string(what) + ": " + detail + " (" + std::to_string(config_.attempts) + " attempts)");
}

// ---- Units -------------------------------------------------------------------------------

double PtuDriver::to_deg(Axis axis, double steps) const {
  const ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
  const int sign = axis == Axis::kPan ? config_.pan_sign : config_.tilt_sign;
  return sign * steps * cal.degrees_per_step();
}

std::int32_t PtuDriver::to_steps(Axis axis, double deg) const {
  const ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
  const int sign = axis == Axis::kPan ? config_.pan_sign : config_.tilt_sign;
  try {
    return cal.to_steps(sign * deg);
  } catch (const ptu::PtuRangeError& e) {
    throw std::invalid_argument(std::string(axis_name(axis)) + ": " + e.what());
  }
}

double PtuDriver::speed_steps(Axis axis) const {
  return axis == Axis::kPan ? pan_speed_ : tilt_speed_;
}

const ptu::AxisCalibration& PtuDriver::calibration(Axis axis) const {
  return axis == Axis::kPan ? pan_ : tilt_;
}

PtuMetrics PtuDriver::metrics() const {
  PtuMetrics m = metrics_;
  m.parser = parser_.counters();
  m.disconnects = link_state_.disconnects();
  m.reconnects = link_state_.reconnects();
  m.reconnect_failures = link_state_.reconnect_failures();
  return m;
}

// ---- PanTilt -----------------------------------------------------------------------------

PanTiltLimits PtuDriver::limits() const {
  PanTiltLimits l;
  const auto range = [this](Axis axis, double& lo, double& hi) {
    const ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
    const double a = to_deg(axis, cal.min_steps);
    const double b = to_deg(axis, cal.max_steps);
    lo = std::min(a, b);
    hi = std::max(a, b);
  };
  range(Axis::kPan, l.pan_min_deg, l.pan_max_deg);
  range(Axis::kTilt, l.tilt_min_deg, l.tilt_max_deg);
  l.max_pan_speed_deg_s = config_.max_speed_deg_s;
  l.max_tilt_speed_deg_s = config_.max_speed_deg_s;
  return l;
}

void PtuDriver::set_speed(double pan_deg_s, double tilt_deg_s) {
  if (!(pan_deg_s > 0.0) || !(tilt_deg_s > 0.0) || !std::isfinite(pan_deg_s) ||
      !std::isfinite(tilt_deg_s)) {
    throw std::invalid_argument("pan-tilt: speeds must be positive and finite");
  }
  require_connected("set speed");
  const double pan = std::min(pan_deg_s, config_.max_speed_deg_s);
  const double tilt = std::min(tilt_deg_s, config_.max_speed_deg_s);
  const std::int32_t ps = pan_.rate_to_steps(pan);
  const std::int32_t ts = tilt_.rate_to_steps(tilt);
  command({ptu::format_speed(Axis::kPan, ps), ptu::format_speed(Axis::kTilt, ts)}, "set speed",
          plain_success);
  pan_speed_ = ps;
  tilt_speed_ = ts;
}

void PtuDriver::set_acceleration(double pan_deg_s2, double tilt_deg_s2) {
  require_connected("set acceleration");
  std::vector<std::string> commands;
  try {
    commands = {ptu::format_acceleration_deg(Axis::kPan, pan_deg_s2, pan_),
                ptu::format_acceleration_deg(Axis::kTilt, tilt_deg_s2, tilt_)};
  } catch (const ptu::PtuRangeError& e) {
    throw std::invalid_argument(std::string("pan-tilt acceleration: ") + e.what());
  }
  command(commands, "set acceleration", plain_success);
}

void PtuDriver::move_to(double pan_deg, double tilt_deg) {
  require_connected("move");
  const std::int32_t p = to_steps(Axis::kPan, pan_deg);
  const std::int32_t t = to_steps(Axis::kTilt, tilt_deg);
  limit_hit_.reset();
  at_rest_ = false;
  command({ptu::format_position(Axis::kPan, p), ptu::format_position(Axis::kTilt, t)}, "move",
          plain_success);
  pan_target_ = p;
  tilt_target_ = t;
}

void PtuDriver::wait(double timeout_s) {
  require_connected("wait");
  const double deadline = clock_.now_s() + timeout_s;
  for (int attempt = 0;; ++attempt) {
    const double left = deadline - clock_.now_s();
    if (left <= 0.0 || attempt >= config_.attempts) {
      char text[96];
      std::snprintf(text, sizeof text, "wait: move not finished within %.1f s", timeout_s);
      raise(DeviceErrorKind::kTimeout, text);
    }
    if (attempt > 0) ++metrics_.retries;
    try {
      const std::vector<PtuReply> r = exchange({ptu::format_await()}, left);
      if (plain_success(r[0])) {
        at_rest_ = !limit_hit_;  // at its targets (unless a limit switch stopped it)
        break;
      }
      if (r[0].kind == PtuReply::Kind::kError) ++metrics_.refusals;
    } catch (const DeviceError& e) {
      if (e.kind() == DeviceErrorKind::kDisconnected) throw;
      // Timeout: the loop ends with the deadline; garbled: ask again.
    }
  }
  if (limit_hit_) {
    const Axis axis = *limit_hit_;
    hold_targets();  // the axis stopped at its limit switch: where it is is its target
    raise(DeviceErrorKind::kFault, std::string("wait: the ") + axis_name(axis) +
                                       " axis hit its limit switch (!" +
                                       (axis == Axis::kPan ? "P" : "T") + ")");
  }
}

bool PtuDriver::axis_plausible(Axis axis, std::int32_t v, double dt_s) const {
  const ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
  if (v < cal.min_steps || v > cal.max_steps) return false;
  const std::int32_t target = axis == Axis::kPan ? pan_target_ : tilt_target_;
  if (at_rest_) return v == target;  // still: exactly where it stopped
  if (!last_read_) return true;
  const std::int32_t last = axis == Axis::kPan ? last_read_->pan : last_read_->tilt;
  const double margin = std::ceil(config_.plausibility_margin_deg / cal.degrees_per_step());
  // Moving: on the way from the last reading towards the target, no faster than the speed.
  if (v < std::min(last, target) - margin || v > std::max(last, target) + margin) return false;
  return std::abs(v - last) <= speed_steps(axis) * dt_s + margin;
}

bool PtuDriver::readings_agree(const StepReading& a, const StepReading& b, double window_s) const {
  const double dt = std::abs(a.stamp_s - b.stamp_s) + window_s;
  const auto close = [&](Axis axis, std::int32_t x, std::int32_t y) {
    const ptu::AxisCalibration& cal = axis == Axis::kPan ? pan_ : tilt_;
    const double margin = std::ceil(config_.plausibility_margin_deg / cal.degrees_per_step());
    return std::abs(x - y) <= speed_steps(axis) * dt + margin;
  };
  return close(Axis::kPan, a.pan, b.pan) && close(Axis::kTilt, a.tilt, b.tilt);
}

PtuDriver::StepReading PtuDriver::read_steps() {
  const std::vector<std::string> query = {ptu::format_position_query(Axis::kPan),
                                          ptu::format_position_query(Axis::kTilt)};
  const std::size_t query_bytes = query[0].size() + query[1].size();
  std::optional<StepReading> candidate;
  DeviceErrorKind failure = DeviceErrorKind::kProtocol;
  std::string detail = "no reading";
  for (int attempt = 0; attempt <= config_.attempts; ++attempt) {
    if (attempt > 0) ++metrics_.retries;
    // Both axes in one write, so the two are read as close together as the line allows.
    const double t0 = clock_.now_s();
    std::vector<PtuReply> replies;
    try {
      replies = exchange(query, config_.command_timeout_s);
    } catch (const DeviceError& e) {
      if (e.kind() == DeviceErrorKind::kDisconnected) throw;
      failure = e.kind();
      detail = e.what();
      continue;
    }
    const std::optional<std::int32_t> p = exact<std::int32_t>(replies[0]);
    const std::optional<std::int32_t> t = exact<std::int32_t>(replies[1]);
    if (!p || !t) {
      for (const PtuReply& r : replies) {
        if (r.kind == PtuReply::Kind::kError) {
          ++metrics_.refusals;
        } else {
          ++metrics_.garbled;
          needs_resync_ = true;
        }
      }
      failure = DeviceErrorKind::kProtocol;
      detail = "no position in '" + replies[0].text + "', '" + replies[1].text + "'";
      continue;
    }
    const double t1 = clock_.now_s();
    // The unit samples an axis when its query's delimiter arrives: the tilt (the axis
    // that moves during a sweep) once the whole query is on the line, the pan three
    // bytes earlier.
    const double stamp = std::min(
        t1, t0 + static_cast<double>(query_bytes) * link_.byte_time_s() + config_.sample_latency_s);
    const StepReading r{stamp, *p, *t};
    const double window = t1 - t0;  // the unit took its reading somewhere in here
    const double dt = last_read_ ? std::abs(r.stamp_s - last_read_->stamp_s) + window : 0.0;
    const bool plausible =
        axis_plausible(Axis::kPan, r.pan, dt) && axis_plausible(Axis::kTilt, r.tilt, dt);
    // A reading the motion cannot explain is believed once a second one agrees with it
    // (the unit was moved by someone else, rebooted, or stopped short).
    const bool confirmed = candidate && readings_agree(*candidate, r, window) &&
                           r.pan >= pan_.min_steps && r.pan <= pan_.max_steps &&
                           r.tilt >= tilt_.min_steps && r.tilt <= tilt_.max_steps;
    if (plausible || confirmed) {
      if (confirmed && !plausible && at_rest_) {
        pan_target_ = r.pan;
        tilt_target_ = r.tilt;
      }
      last_read_ = r;
      return r;
    }
    ++metrics_.implausible_positions;
    failure = DeviceErrorKind::kProtocol;
    detail = "readings disagree or lie outside the limits";
    candidate = r;
  }
  raise(failure, "position: " + detail);
}

PanTiltSample PtuDriver::position() {
  require_connected("position");
  const StepReading r = read_steps();
  return {r.stamp_s, to_deg(Axis::kPan, r.pan), to_deg(Axis::kTilt, r.tilt)};
}

bool PtuDriver::moving() {
  require_connected("moving");
  if (at_rest_) return false;
  const StepReading r = read_steps();
  at_rest_ = r.pan == pan_target_ && r.tilt == tilt_target_;
  // Stopped by a limit switch short of the target: not moving either.
  return !at_rest_ && !limit_hit_;
}

void PtuDriver::hold_targets() {
  at_rest_ = false;
  last_read_.reset();
  const StepReading r = read_steps();
  pan_target_ = r.pan;
  tilt_target_ = r.tilt;
  at_rest_ = true;
}

void PtuDriver::halt() {
  require_connected("halt");
  command({ptu::format_halt()}, "halt", plain_success);
  hold_targets();
}

void PtuDriver::reset() {
  require_connected("reset");
  at_rest_ = false;
  command({ptu::format_reset()}, "reset", plain_success, config_.reset_timeout_s);
  limit_hit_.reset();
  hold_targets();
}

}  // namespace patrol::drivers
