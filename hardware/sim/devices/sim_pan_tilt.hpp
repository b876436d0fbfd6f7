#pragma once

#include "hardware/devices/clock.hpp"
#include "hardware/devices/pan_tilt.hpp"

namespace patrol::sim {

/// How the simulated pan-tilt unit moves and answers.
struct PanTiltModel {
  /// Travel and speed limits. Default: a PTU-46-like unit; the paper's Amtec unit is
  /// comparable (Sec. VI-A gives no figures).
  PanTiltLimits limits{-170.0, 170.0, -47.0, 31.0, 60.0, 60.0};
  /// Acceleration of each axis, deg/s^2 (moves are trapezoidal: the unit does not jump
  /// to its speed, which is why lines need interpolated, not assumed, tilts).
  double acceleration_deg_s2 = 200.0;
  /// Duration of one position query (a serial round trip at 9600 baud), s; the sample is
  /// stamped with its middle.
  double query_s = 0.01;
  /// Reported positions are rounded to this (a PTU step is ~0.013 deg), degrees.
  double resolution_deg = 0.01;
};

/// A simulated pan-tilt unit on simulated time: the position is an exact function of
/// time (one trapezoidal profile per axis and move), sampled by the laser and camera.
class SimPanTilt final : public PanTilt {
 public:
  SimPanTilt(SimClock& clock, PanTiltModel model);

  PanTiltLimits limits() const override { return model_.limits; }
  void set_speed(double pan_deg_s, double tilt_deg_s) override;
  void move_to(double pan_deg, double tilt_deg) override;
  void wait(double timeout_s) override;
  PanTiltSample position() override;
  bool moving() override;
  void halt() override;

  /// The true position at time t (for the simulated sensors and for tests).
  PanTiltSample true_position_at(double t_s) const;
  /// When the current move ends (<= now when the unit is still).
  double move_end_s() const;
  std::size_t queries() const { return queries_; }

 private:
  /// One axis moving from `from` (at rest at t0) to `to` with speed v and acceleration a.
  struct Profile {
    double t0 = 0.0;
    double from = 0.0;
    double to = 0.0;
    double v = 1.0;
    double a = 1.0;
    double duration() const;
    double at(double t) const;
  };
  SimClock& clock_;
  PanTiltModel model_;
  double pan_speed_;
  double tilt_speed_;
  Profile pan_;
  Profile tilt_;
  std::size_t queries_ = 0;
};

}  // namespace patrol::sim
