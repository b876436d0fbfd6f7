#include "hardware/emulators/ptu_emulator.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

namespace patrol::emulators {

PtuEmulator::PtuEmulator(PtuEmulatorOptions options)
    : SerialEmulator("ptu", options.link_path, options.seed), options_(std::move(options)) {
  start();
}

PtuEmulator::~PtuEmulator() { stop(); }

void PtuEmulator::on_power_on(Clock::time_point now) {
  pan_ = AxisState{options_.pan, 0.0, 0, options_.pan.speed, options_.pan.acceleration};
  tilt_ = AxisState{options_.tilt, 0.0, 0, options_.tilt.speed, options_.tilt.acceleration};
  echo_ = true;
  terse_ = false;
  token_.clear();
  token_overflow_ = false;
  queue_.clear();
  awaiting_ = false;
  reset_until_.reset();
  last_tick_ = now;
  // A unit plugged back in greets with its banner; at the first start nobody listens yet.
  if (powered_once_) send(options_.banner + "\r\n");
  powered_once_ = true;
}

void PtuEmulator::inject_limit_hit(ptu::Axis which) {
  std::lock_guard lock(mutex_);
  AxisState& a = which == ptu::Axis::kPan ? pan_ : tilt_;
  a.target = static_cast<std::int32_t>(std::lround(a.position));
  a.position = a.target;
  send(which == ptu::Axis::kPan ? "!P\r\n" : "!T\r\n");
}

double PtuEmulator::position_steps(ptu::Axis which) const {
  std::lock_guard lock(mutex_);
  return which == ptu::Axis::kPan ? pan_.position : tilt_.position;
}

bool PtuEmulator::echo() const {
  std::lock_guard lock(mutex_);
  return echo_;
}

bool PtuEmulator::terse() const {
  std::lock_guard lock(mutex_);
  return terse_;
}

std::uint64_t PtuEmulator::commands() const {
  std::lock_guard lock(mutex_);
  return commands_;
}

bool PtuEmulator::moving() const {
  return pan_.position != pan_.target || tilt_.position != tilt_.target;
}

void PtuEmulator::ok(const std::string& value) {
  send(value.empty() ? std::string("*\r\n") : "* " + value + "\r\n");
}

void PtuEmulator::error(const std::string& message) { send("! " + message + "\r\n"); }

void PtuEmulator::on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) {
  for (const std::uint8_t byte : bytes) {
    const char c = static_cast<char>(byte);
    if (echo_) send(std::string_view(&c, 1));
    if (c == ' ' || c == '\r' || c == '\n') {
      if (token_overflow_) {
        error("Illegal command");
      } else if (!token_.empty()) {
        queue_.push_back(token_);
        process_queue(now);  // at once, so "ED" stops the echo of what follows
      }
      token_.clear();
      token_overflow_ = false;
      continue;
    }
    if (token_.size() >= 32) {
      token_overflow_ = true;
      continue;
    }
    token_.push_back(static_cast<char>(std::toupper(byte)));
  }
  process_queue(now);
}

void PtuEmulator::process_queue(Clock::time_point now) {
  while (!queue_.empty() && !awaiting_ && !reset_until_) {
    const std::string command = queue_.front();
    queue_.pop_front();
    execute(command, now);
  }
}

void PtuEmulator::execute(const std::string& command, Clock::time_point now) {
  ++commands_;
  if (chance(faults_.refuse_probability)) {
    ++counters_.refused_commands;
    error("Illegal command argument");
    return;
  }
  // Split into the letters and an optional signed integer argument.
  std::size_t split = 0;
  while (split < command.size() && std::isalpha(static_cast<unsigned char>(command[split]))) {
    ++split;
  }
  const std::string name = command.substr(0, split);
  std::optional<std::int32_t> arg;
  if (split < command.size()) {
    std::int32_t v = 0;
    const char* begin = command.data() + split;
    const char* end = command.data() + command.size();
    const auto [ptr, ec] = std::from_chars(begin, end, v);
    if (ec != std::errc{} || ptr != end) {
      error("Illegal command argument");
      return;
    }
    arg = v;
  }
  const auto no_arg = [&] {
    if (arg) error("Illegal command argument");
    return !arg.has_value();
  };
  const auto axis_word = [](char letter) { return letter == 'P' ? "Pan" : "Tilt"; };

  if (name == "FT" || name == "FV") {
    if (no_arg()) {
      terse_ = name == "FT";
      ok();
    }
  } else if (name == "ED" || name == "EE") {
    if (no_arg()) {
      echo_ = name == "EE";
      ok();
    }
  } else if (name == "CI" || name == "CV") {
    if (no_arg()) ok();  // only position control is modelled
  } else if (name == "A") {
    if (no_arg()) {
      if (moving()) {
        awaiting_ = true;  // the reply and later commands wait for the motion
      } else {
        ok();
      }
    }
  } else if (name == "H" || name == "HP" || name == "HT") {
    if (no_arg()) {
      for (AxisState* a : {&pan_, &tilt_}) {
        if (name == "H" || (name == "HP" && a == &pan_) || (name == "HT" && a == &tilt_)) {
          a->target = static_cast<std::int32_t>(std::lround(a->position));
          a->position = a->target;
        }
      }
      ok();
    }
  } else if (name == "R") {
    if (no_arg()) reset_until_ = now + options_.reset_time;
  } else if (name.size() == 2 && (name[0] == 'P' || name[0] == 'T')) {
    AxisState& a = axis(name[0]);
    const char* word = axis_word(name[0]);
    char text[96];
    switch (name[1]) {
      case 'P':
      case 'O':
        if (!arg) {
          const auto pos = std::lround(a.position);
          if (terse_) {
            ok(std::to_string(pos));
          } else {
            ok(std::string("Current ") + word + " position is " + std::to_string(pos));
          }
          return;
        } else {
          const std::int64_t target =
              name[1] == 'P' ? *arg : static_cast<std::int64_t>(a.target) + *arg;
          if (target > a.limits.max_steps) {
            error(std::string("Maximum allowable ") + word + " position exceeded");
          } else if (target < a.limits.min_steps) {
            error(std::string("Minimum allowable ") + word + " position exceeded");
          } else {
            a.target = static_cast<std::int32_t>(target);
            ok();
          }
        }
        return;
      case 'S':
        if (!arg) {
          ok(terse_ ? std::to_string(a.speed)
                    : std::string("Target ") + word + " speed is " + std::to_string(a.speed) +
                          " positions/sec");
        } else if (*arg <= 0 || *arg > a.limits.max_speed) {
          error(std::string("Maximum allowable ") + word + " speed exceeded");
        } else {
          a.speed = *arg;
          ok();
        }
        return;
      case 'A':
        if (!arg) {
          ok(std::to_string(a.acceleration));
        } else if (*arg <= 0) {
          error("Illegal command argument");
        } else {
          a.acceleration = *arg;
          ok();
        }
        return;
      case 'R':
        if (no_arg()) {
          std::snprintf(text, sizeof text, "%.4f", a.limits.arcsec_per_step);
          ok(terse_ ? std::string(text)
                    : std::string(word) + " resolution is " + text + " seconds arc per position");
        }
        return;
      case 'N':
        if (no_arg()) ok(std::to_string(a.limits.min_steps));
        return;
      case 'X':
        if (no_arg()) ok(std::to_string(a.limits.max_steps));
        return;
      default:
        error("Illegal command");
        return;
    }
  } else {
    error("Illegal command");
  }
}

void PtuEmulator::on_tick(Clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - last_tick_).count();
  last_tick_ = now;
  for (AxisState* a : {&pan_, &tilt_}) {
    // Constant-speed motion (acceleration not modelled: a documented simplification).
    const double step = a->speed * dt;
    const double error_steps = a->target - a->position;
    a->position =
        std::abs(error_steps) <= step ? a->target : a->position + std::copysign(step, error_steps);
  }
  if (reset_until_ && now >= *reset_until_) {
    reset_until_.reset();
    pan_.position = tilt_.position = 0.0;
    pan_.target = tilt_.target = 0;
    ok();
  }
  if (awaiting_ && !moving()) {
    awaiting_ = false;
    ok();
  }
  process_queue(now);
}

}  // namespace patrol::emulators
