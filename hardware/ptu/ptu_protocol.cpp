#include "hardware/ptu/ptu_protocol.hpp"

#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>

namespace patrol::ptu {

namespace {

char axis_letter(Axis axis) { return axis == Axis::kPan ? 'P' : 'T'; }

std::string command(Axis axis, char op) { return std::string{axis_letter(axis), op, kDelimiter}; }

std::string command(Axis axis, char op, std::int32_t value) {
  return std::string{axis_letter(axis), op} + std::to_string(value) + kDelimiter;
}

std::string plain(std::string_view name) { return std::string(name) + kDelimiter; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

}  // namespace

std::vector<std::string> startup_commands() { return {plain("FT"), plain("ED"), plain("CI")}; }

std::string format_resolution_query(Axis axis) { return command(axis, 'R'); }
std::string format_min_query(Axis axis) { return command(axis, 'N'); }
std::string format_max_query(Axis axis) { return command(axis, 'X'); }
std::string format_position(Axis axis, std::int32_t steps) { return command(axis, 'P', steps); }
std::string format_position_query(Axis axis) { return command(axis, 'P'); }
std::string format_speed(Axis axis, std::int32_t steps_per_s) {
  return command(axis, 'S', steps_per_s);
}
std::string format_speed_query(Axis axis) { return command(axis, 'S'); }
std::string format_acceleration(Axis axis, std::int32_t steps_per_s2) {
  return command(axis, 'A', steps_per_s2);
}
std::string format_await() { return plain("A"); }
std::string format_halt() { return plain("H"); }
std::string format_halt(Axis axis) { return std::string{'H', axis_letter(axis), kDelimiter}; }
std::string format_reset() { return plain("R"); }

std::int32_t AxisCalibration::to_steps(double deg) const {
  if (!(arcsec_per_step > 0.0)) throw PtuRangeError("PTU axis resolution unknown");
  if (!std::isfinite(deg)) throw PtuRangeError("PTU angle is not finite");
  const double steps = std::round(deg / degrees_per_step());
  if (steps < min_steps || steps > max_steps) {
    std::ostringstream msg;
    msg << "PTU angle " << deg << " deg is outside the axis limits [" << to_degrees(min_steps)
        << ", " << to_degrees(max_steps) << "] deg";
    throw PtuRangeError(msg.str());
  }
  return static_cast<std::int32_t>(steps);
}

std::int32_t AxisCalibration::rate_to_steps(double deg_per_s) const {
  if (!(arcsec_per_step > 0.0)) throw PtuRangeError("PTU axis resolution unknown");
  if (!std::isfinite(deg_per_s) || deg_per_s <= 0.0) {
    throw PtuRangeError("PTU rate must be positive and finite");
  }
  const double steps = std::round(deg_per_s / degrees_per_step());
  if (steps > std::numeric_limits<std::int32_t>::max()) {
    throw PtuRangeError("PTU rate too large");
  }
  return steps < 1.0 ? 1 : static_cast<std::int32_t>(steps);
}

std::string format_position_deg(Axis axis, double deg, const AxisCalibration& calibration) {
  return format_position(axis, calibration.to_steps(deg));
}
std::string format_speed_deg(Axis axis, double deg_per_s, const AxisCalibration& calibration) {
  return format_speed(axis, calibration.rate_to_steps(deg_per_s));
}
std::string format_acceleration_deg(Axis axis, double deg_per_s2,
                                    const AxisCalibration& calibration) {
  return format_acceleration(axis, calibration.rate_to_steps(deg_per_s2));
}

std::optional<double> PtuReply::number() const {
  // The first token that parses as a number: terse "* 185.1428" and verbose
  // "* Pan resolution is 185.1428 seconds arc per position" both work.
  std::size_t i = 0;
  while (i < text.size()) {
    const char c = text[i];
    const bool starts = (c >= '0' && c <= '9') ||
                        ((c == '-' || c == '+' || c == '.') && i + 1 < text.size() &&
                         ((text[i + 1] >= '0' && text[i + 1] <= '9') || text[i + 1] == '.'));
    if (starts) {
      std::size_t begin = i + (c == '+' ? 1 : 0);
      double value = 0.0;
      const auto [end, ec] = std::from_chars(text.data() + begin, text.data() + text.size(), value);
      if (ec == std::errc{} && std::isfinite(value)) return value;
      i = static_cast<std::size_t>(end - text.data()) + 1;
      continue;
    }
    ++i;
  }
  return std::nullopt;
}

std::optional<std::int32_t> PtuReply::integer() const {
  const auto v = number();
  if (!v || std::round(*v) != *v || *v < std::numeric_limits<std::int32_t>::min() ||
      *v > std::numeric_limits<std::int32_t>::max()) {
    return std::nullopt;
  }
  return static_cast<std::int32_t>(*v);
}

PtuReply classify_line(std::string_view line) {
  PtuReply reply;
  const std::size_t marker = line.find_first_of("*!");
  if (marker == std::string_view::npos) {
    reply.kind = PtuReply::Kind::kUnparsed;
    reply.text = std::string(trim(line));
    return reply;
  }
  const std::string_view rest = line.substr(marker + 1);
  if (line[marker] == '*') {
    reply.kind = PtuReply::Kind::kSuccess;
    reply.text = std::string(trim(rest));
    return reply;
  }
  const std::string_view message = trim(rest);
  if (message == "P" || message == "T") {
    reply.kind = PtuReply::Kind::kLimitHit;
    reply.axis = message == "P" ? Axis::kPan : Axis::kTilt;
    reply.text = std::string(message);
    return reply;
  }
  reply.kind = PtuReply::Kind::kError;
  reply.text = std::string(message);
  return reply;
}

std::vector<PtuReply> PtuReplyParser::feed(std::string_view bytes) {
  std::vector<PtuReply> replies;
  feed(bytes, replies);
  return replies;
}

void PtuReplyParser::reset() {
  line_.clear();
  discarding_ = false;
}

void PtuReplyParser::feed(std::string_view bytes, std::vector<PtuReply>& replies) {
  for (const char c : bytes) {
    if (c == '\r' || c == '\n') {
      if (discarding_) {
        discarding_ = false;
      } else if (!trim(line_).empty()) {
        finish_line(replies);
      }
      line_.clear();
      continue;
    }
    if (discarding_) continue;
    if (line_.size() >= kMaxLineLength) {
      ++counters_.overlong_lines;
      line_.clear();
      discarding_ = true;
      continue;
    }
    line_.push_back(c);
  }
}

void PtuReplyParser::finish_line(std::vector<PtuReply>& replies) {
  PtuReply reply = classify_line(line_);
  const std::size_t marker = line_.find_first_of("*!");
  if (marker != std::string::npos) {
    counters_.echo_bytes += trim(std::string_view(line_).substr(0, marker)).size();
  }
  switch (reply.kind) {
    case PtuReply::Kind::kSuccess:
      ++counters_.replies;
      break;
    case PtuReply::Kind::kError:
      ++counters_.replies;
      ++counters_.errors;
      break;
    case PtuReply::Kind::kLimitHit:
      ++counters_.limit_hits;
      break;
    case PtuReply::Kind::kUnparsed:
      ++counters_.unparsed_lines;
      break;
  }
  replies.push_back(std::move(reply));
}

}  // namespace patrol::ptu
