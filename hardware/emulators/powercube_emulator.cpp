#include "hardware/emulators/powercube_emulator.hpp"

#include <algorithm>
#include <cmath>

namespace patrol::emulators {

namespace pc = patrol::powercube;

PowerCubeEmulator::PowerCubeEmulator(PowerCubeEmulatorOptions options)
    : SerialEmulator("powercube", options.link_path, options.seed), options_(std::move(options)) {
  start();
}

PowerCubeEmulator::~PowerCubeEmulator() { stop(); }

void PowerCubeEmulator::on_power_on(Clock::time_point now) {
  for (auto [m, o] : {std::pair{&pan_, &options_.pan}, std::pair{&tilt_, &options_.tilt}}) {
    *m = Module{};
    m->o = *o;
    m->max_vel = o->max_vel;
    m->max_acc = o->max_acc;
  }
  decoder_.reset();
  last_tick_ = now;
}

PowerCubeEmulator::Module* PowerCubeEmulator::find(int id) {
  if (id == pan_.o.id) return &pan_;
  if (id == tilt_.o.id) return &tilt_;
  return nullptr;
}

const PowerCubeEmulator::Module* PowerCubeEmulator::find(int id) const {
  if (id == pan_.o.id) return &pan_;
  if (id == tilt_.o.id) return &tilt_;
  return nullptr;
}

double PowerCubeEmulator::position_rad(int module_id) const {
  std::lock_guard lock(mutex_);
  const Module* m = find(module_id);
  return m != nullptr ? m->position : std::nan("");
}

std::uint32_t PowerCubeEmulator::state(int module_id) const {
  std::lock_guard lock(mutex_);
  const Module* m = find(module_id);
  return m != nullptr ? state_of(*m) : 0;
}

std::uint64_t PowerCubeEmulator::frames_ignored() const {
  std::lock_guard lock(mutex_);
  return ignored_;
}

std::uint32_t PowerCubeEmulator::state_of(const Module& m) const {
  std::uint32_t s = m.limit_bits;
  if (m.error) s |= kStateError;
  if (m.homed) s |= kStateHomeOk;
  s |= m.position != m.target ? kStateMotion : kStateRampEnd;
  return s;
}

void PowerCubeEmulator::reply(const Module& module, std::vector<std::uint8_t> data) {
  send(pc::encode({module.o.id, pc::Direction::kFromModule, std::move(data)}));
}

void PowerCubeEmulator::on_input(std::span<const std::uint8_t> bytes, Clock::time_point) {
  std::vector<pc::DecodedFrame> frames;
  decoder_.feed(bytes, frames);
  for (const pc::DecodedFrame& f : frames) {
    if (!f.checksum_ok || f.message.direction != pc::Direction::kToModule ||
        find(f.message.module_id) == nullptr) {
      ++ignored_;
      continue;
    }
    execute(f.message);
  }
}

void PowerCubeEmulator::execute(const pc::Message& msg) {
  Module& m = *find(msg.module_id);
  const std::vector<std::uint8_t>& d = msg.data;
  const std::uint8_t cmd = d[0];
  if (chance(faults_.refuse_probability)) {
    // No NAK exists: a module that did not take a command does not answer it.
    ++counters_.refused_commands;
    return;
  }
  const auto float_at = [&](std::size_t i) {
    return static_cast<double>(pc::bytes_float(std::span<const std::uint8_t, 4>(d.data() + i, 4)));
  };
  const auto with_float = [&](std::uint8_t param, double v) {
    std::vector<std::uint8_t> out{pc::kCmdGetParameter, param};
    const auto b = pc::float_bytes(static_cast<float>(v));
    out.insert(out.end(), b.begin(), b.end());
    return out;
  };
  switch (cmd) {
    case pc::kCmdReset:
      m.error = false;
      m.target = m.position;
      reply(m, {cmd});
      return;
    case pc::kCmdHome:
      m.homed = true;
      m.target = 0.0;  // homing drives to the home position at the max velocity
      reply(m, {cmd});
      return;
    case pc::kCmdHalt:
      m.target = m.position;
      reply(m, {cmd});
      return;
    case pc::kCmdGetParameter: {
      if (d.size() != 2) break;
      const std::uint8_t p = d[1];
      switch (p) {
        case pc::kParamPosition:
          reply(m, with_float(p, m.position));
          return;
        case pc::kParamVelocity:
          reply(m, with_float(p, m.position == m.target ? 0.0 : m.max_vel));
          return;
        case pc::kParamMinPosition:
          reply(m, with_float(p, m.o.min_rad));
          return;
        case pc::kParamMaxPosition:
          reply(m, with_float(p, m.o.max_rad));
          return;
        case pc::kParamMaxVelocity:
          reply(m, with_float(p, m.max_vel));
          return;
        case pc::kParamMaxAcceleration:
          reply(m, with_float(p, m.max_acc));
          return;
        case pc::kParamState: {
          const std::uint32_t s = state_of(m);
          reply(m, {pc::kCmdGetParameter, p, static_cast<std::uint8_t>(s & 0xFF),
                    static_cast<std::uint8_t>((s >> 8) & 0xFF),
                    static_cast<std::uint8_t>((s >> 16) & 0xFF),
                    static_cast<std::uint8_t>((s >> 24) & 0xFF)});
          return;
        }
        default:
          break;
      }
      break;
    }
    case pc::kCmdSetParameter: {
      if (d.size() != 6) break;
      const double v = float_at(2);
      if (d[1] == pc::kParamMaxVelocity && v > 0.0) {
        m.max_vel = std::min(v, m.o.limit_vel);
      } else if (d[1] == pc::kParamMaxAcceleration && v > 0.0) {
        m.max_acc = v;
      } else {
        break;
      }
      reply(m, {cmd, d[1]});
      return;
    }
    case pc::kCmdSetMotion: {
      if (d.size() != 6 || d[1] != pc::kMotionRamp || m.error) break;
      const double goal = float_at(2);
      m.limit_bits = goal < m.o.min_rad ? kStateLimit1 : goal > m.o.max_rad ? kStateLimit2 : 0;
      m.target = std::clamp(goal, m.o.min_rad, m.o.max_rad);
      // The reply carries the short state byte after the ids (Bosch `amtec`); unverified.
      reply(m, {cmd, d[1], static_cast<std::uint8_t>(state_of(m) & 0xFF)});
      return;
    }
    default:
      break;
  }
  // A command the model does not know: the module sets its error state and answers
  // nothing (what a real module does is unverified).
  m.error = true;
}

void PowerCubeEmulator::on_tick(Clock::time_point now) {
  const double dt = std::chrono::duration<double>(now - last_tick_).count();
  last_tick_ = now;
  for (Module* m : {&pan_, &tilt_}) {
    const double step = m->max_vel * dt;
    const double error = m->target - m->position;
    m->position = std::abs(error) <= step ? m->target : m->position + std::copysign(step, error);
  }
}

}  // namespace patrol::emulators
