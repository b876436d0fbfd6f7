#include "hardware/sim/devices/sim_pan_tilt.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "hardware/devices/device_error.hpp"

namespace patrol::sim {

double SimPanTilt::Profile::duration() const {
  const double d = std::abs(to - from);
  if (d == 0.0) return 0.0;
  const double t_acc = v / a;
  if (a * t_acc * t_acc >= d) return 2.0 * std::sqrt(d / a);  // never reaches speed v
  return 2.0 * t_acc + (d - a * t_acc * t_acc) / v;
}

double SimPanTilt::Profile::at(double t) const {
  const double d = std::abs(to - from);
  const double T = duration();
  const double tau = std::clamp(t - t0, 0.0, T);
  if (d == 0.0 || tau >= T) return tau >= T ? to : from;
  const double t_acc = std::min(v / a, 0.5 * T);
  double s;
  if (tau < t_acc) {
    s = 0.5 * a * tau * tau;
  } else if (tau <= T - t_acc) {
    s = 0.5 * a * t_acc * t_acc + (a * t_acc) * (tau - t_acc);
  } else {
    s = d - 0.5 * a * (T - tau) * (T - tau);
  }
  return from + std::copysign(s, to - from);
}

SimPanTilt::SimPanTilt(SimClock& clock, PanTiltModel model)
    : clock_(clock),
      model_(model),
      pan_speed_(model.limits.max_pan_speed_deg_s),
      tilt_speed_(model.limits.max_tilt_speed_deg_s) {
  pan_.a = tilt_.a = model_.acceleration_deg_s2;
  pan_.v = pan_speed_;
  tilt_.v = tilt_speed_;
}

void SimPanTilt::set_speed(double pan_deg_s, double tilt_deg_s) {
  if (!(pan_deg_s > 0.0) || !(tilt_deg_s > 0.0))
    throw std::invalid_argument("pan-tilt speeds must be positive");
  // The device clamps to its limits, as a real unit does.
  pan_speed_ = std::min(pan_deg_s, model_.limits.max_pan_speed_deg_s);
  tilt_speed_ = std::min(tilt_deg_s, model_.limits.max_tilt_speed_deg_s);
}

void SimPanTilt::move_to(double pan_deg, double tilt_deg) {
  const PanTiltLimits& l = model_.limits;
  if (pan_deg < l.pan_min_deg || pan_deg > l.pan_max_deg || tilt_deg < l.tilt_min_deg ||
      tilt_deg > l.tilt_max_deg) {
    throw std::invalid_argument("pan-tilt target (" + std::to_string(pan_deg) + ", " +
                                std::to_string(tilt_deg) + ") deg is outside the limits");
  }
  const double now = clock_.now_s();
  const PanTiltSample here = true_position_at(now);
  // A new move starts from rest where the unit is (a simplification: a real unit
  // blends velocities; the acquisition only commands moves from rest).
  pan_ = Profile{now, here.pan_deg, pan_deg, pan_speed_, model_.acceleration_deg_s2};
  tilt_ = Profile{now, here.tilt_deg, tilt_deg, tilt_speed_, model_.acceleration_deg_s2};
}

double SimPanTilt::move_end_s() const {
  return std::max(pan_.t0 + pan_.duration(), tilt_.t0 + tilt_.duration());
}

void SimPanTilt::wait(double timeout_s) {
  const double end = move_end_s();
  if (end > clock_.now_s() + timeout_s) {
    clock_.sleep_for(timeout_s);
    throw DeviceError(DeviceErrorKind::kTimeout, "sim pan-tilt",
                      "move not finished within " + std::to_string(timeout_s) + " s");
  }
  clock_.sleep_until(end);
}

PanTiltSample SimPanTilt::position() {
  ++queries_;
  const double t_mid = clock_.now_s() + 0.5 * model_.query_s;
  clock_.sleep_for(model_.query_s);
  PanTiltSample s = true_position_at(t_mid);
  const double q = model_.resolution_deg;
  if (q > 0.0) {
    s.pan_deg = q * std::round(s.pan_deg / q);
    s.tilt_deg = q * std::round(s.tilt_deg / q);
  }
  return s;
}

bool SimPanTilt::moving() { return move_end_s() > clock_.now_s(); }

void SimPanTilt::halt() {
  const double now = clock_.now_s();
  const PanTiltSample here = true_position_at(now);
  pan_ = Profile{now, here.pan_deg, here.pan_deg, pan_speed_, model_.acceleration_deg_s2};
  tilt_ = Profile{now, here.tilt_deg, here.tilt_deg, tilt_speed_, model_.acceleration_deg_s2};
}

PanTiltSample SimPanTilt::true_position_at(double t_s) const {
  return {t_s, pan_.at(t_s), tilt_.at(t_s)};
}

}  // namespace patrol::sim
