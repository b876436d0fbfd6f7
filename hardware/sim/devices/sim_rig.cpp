#include "hardware/sim/devices/sim_rig.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

namespace patrol::sim {
namespace {
double rad(double deg) { return deg * std::numbers::pi / 180.0; }
}  // namespace

std::uint64_t mix_seed(std::uint64_t a, std::uint64_t b) {
  // splitmix64 of a combination: cheap and well spread.
  std::uint64_t z = a * 0x9E3779B97F4A7C15ULL + b + 0x632BE59BD9B4E019ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// ---- LaserModel --------------------------------------------------------------------------

int LaserModel::beams() const { return static_cast<int>(std::lround(fov_deg / step_deg)) + 1; }

void LaserModel::validate() const {
  const auto is = [](double a, double b) { return std::abs(a - b) < 1e-9; };
  const bool step_ok = is(step_deg, 0.25) || is(step_deg, 0.5) || is(step_deg, 1.0);
  const bool mode_ok = (is(fov_deg, 100.0) && step_ok) ||
                       (is(fov_deg, 180.0) && (is(step_deg, 0.5) || is(step_deg, 1.0)));
  if (!mode_ok) {
    throw std::invalid_argument("LMS 200 has no mode of " + std::to_string(fov_deg) + " deg at " +
                                std::to_string(step_deg) +
                                " deg (100 deg at 0.25/0.5/1, 180 deg at 0.5/1)");
  }
  if (!(mirror_hz > 0.0) || !(max_range_m > min_range_m) || !(range_sigma_m >= 0.0))
    throw std::invalid_argument("LMS 200 model: need mirror_hz > 0, max > min range, sigma >= 0");
}

double LaserModel::line_rate_hz() const {
  // Interlacing (see mirror_hz): 1 deg -> 75 Hz, 0.5 -> 37.5 Hz, 0.25 -> 18.75 Hz.
  return step_deg >= 1.0 ? mirror_hz : mirror_hz * step_deg;
}

// ---- SimRig ------------------------------------------------------------------------------

SimRig::SimRig(const World& world, SimRigParams params)
    : world_(world),
      params_(std::move(params)),
      pantilt_(clock_, params_.pantilt),
      laser_(*this),
      camera_(*this),
      odometry_(*this) {
  params_.laser.validate();
}

void SimRig::teleport(const Transform& T_world_robot) {
  if (stops_ > 0) {
    // The true planar increment, disturbed as wheel odometry would be (Sec. VI-C: the
    // reference model is built by sequential registration started from odometry).
    const Transform delta = T_world_robot_.inverse() * T_world_robot;
    const double dx = delta.translation().x();
    const double dy = delta.translation().y();
    const double dyaw = std::atan2(delta.linear()(1, 0), delta.linear()(0, 0));
    const double dist = std::hypot(dx, dy);
    std::mt19937_64 rng(mix_seed(params_.seed, 0x0D0ULL + stops_));
    std::normal_distribution<double> n(0.0, 1.0);
    const OdometryModel& m = params_.odometry;
    const double ex = n(rng) * m.translation_sigma_per_m * dist;
    const double ey = n(rng) * m.translation_sigma_per_m * dist;
    const double eyaw = n(rng) * (m.yaw_sigma_per_rad * std::abs(dyaw) + m.yaw_sigma_per_m * dist);
    T_odom_robot_ = T_odom_robot_ * planar_pose(dx + ex, dy + ey, dyaw + eyaw);
  }
  T_world_robot_ = T_world_robot;
  ++stops_;
}

// ---- SimLaser ----------------------------------------------------------------------------

LaserScannerInfo SimLaser::info() const {
  const LaserModel& m = rig_.params_.laser;
  return {"simulated SICK LMS 200", m.first_angle_deg(), m.step_deg, m.beams(),
          m.line_rate_hz(),         m.max_range_m};
}

void SimLaser::start() {
  // Lines come at fixed times k / rate; the first one returned is the next to complete.
  const double rate = rig_.params_.laser.line_rate_hz();
  next_line_ = static_cast<std::uint64_t>(std::floor(rig_.clock_.now_s() * rate)) + 1;
  streaming_ = true;
}

LaserLine SimLaser::read_line(double timeout_s) {
  if (rig_.faults_.laser) {
    rig_.clock_.sleep_for(timeout_s);
    throw DeviceError(*rig_.faults_.laser, "sim laser", "injected fault");
  }
  if (!streaming_) {
    rig_.clock_.sleep_for(timeout_s);
    throw DeviceError(DeviceErrorKind::kTimeout, "sim laser", "not streaming (start() first)");
  }
  const double t = static_cast<double>(next_line_) / rig_.params_.laser.line_rate_hz();
  if (t > rig_.clock_.now_s() + timeout_s) {
    rig_.clock_.sleep_for(timeout_s);
    throw DeviceError(DeviceErrorKind::kTimeout, "sim laser", "no line within timeout");
  }
  rig_.clock_.sleep_until(t);
  return measure(t, next_line_++);
}

LaserLine SimLaser::measure(double t_s, std::uint64_t line_index) const {
  const LaserModel& m = rig_.params_.laser;
  const PanTiltSample pt = rig_.pantilt_.true_position_at(t_s);
  const Transform T_world_laser =
      rig_.T_world_robot_ * T_robot_laser(rig_.params_.mounting, pt.pan_deg, pt.tilt_deg);
  const Eigen::Vector3d origin = T_world_laser.translation();
  // Noise depends only on (seed, stop, line), so a line is the same whatever was
  // measured before it.
  std::mt19937_64 rng(mix_seed(mix_seed(rig_.params_.seed, rig_.stops_), line_index));
  std::normal_distribution<double> noise(0.0, m.range_sigma_m);

  LaserLine line;
  line.stamp_s = t_s;
  line.first_angle_deg = m.first_angle_deg();
  line.step_deg = m.step_deg;
  const int n = m.beams();
  line.range_mm.resize(static_cast<std::size_t>(n), 0);
  line.no_return.resize(static_cast<std::size_t>(n), NoReturn::kMaxRange);
  line.object_id.resize(static_cast<std::size_t>(n), -1);
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const double a = rad(line.angle_deg(k));
    const Eigen::Vector3d dir =
        T_world_laser.linear() * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
    const double eps = noise(rng);  // drawn for every beam, so beams keep their streams
    // Camera-kind rays stop on windows, so the beam can tell it met glass.
    const auto hit = rig_.world_.cast(origin, dir, m.max_range_m + 1.0, RayKind::camera);
    if (!hit) continue;  // kMaxRange
    if (hit->window) {
      if (hit->distance <= m.max_range_m) line.object_id[k] = hit->object_id;
      continue;  // kMaxRange: glass sends the beam away
    }
    const double r = hit->distance + eps;
    if (r > m.max_range_m) continue;  // kMaxRange
    line.object_id[k] = hit->object_id;
    if (r < m.min_range_m || r < 0.001) {
      line.no_return[k] = NoReturn::kLowSignal;
      continue;
    }
    line.range_mm[k] = static_cast<std::uint16_t>(std::lround(r * 1000.0));
    line.no_return[k] = NoReturn::kNone;
  }
  return line;
}

// ---- SimCamera ---------------------------------------------------------------------------

int SimCamera::width() const { return rig_.params_.mounting.camera.width; }
int SimCamera::height() const { return rig_.params_.mounting.camera.height; }

CameraFrame SimCamera::grab(double timeout_s) {
  if (rig_.faults_.camera) {
    rig_.clock_.sleep_for(timeout_s);
    throw DeviceError(*rig_.faults_.camera, "sim camera", "injected fault");
  }
  const double rate = rig_.params_.camera.frame_rate_hz;
  // The next frame exposed after the call (never a stale one), read out one frame later.
  const auto index = static_cast<std::uint64_t>(std::floor(rig_.clock_.now_s() * rate)) + 1;
  const double t = static_cast<double>(index) / rate;
  if (t + 1.0 / rate > rig_.clock_.now_s() + timeout_s) {
    rig_.clock_.sleep_for(timeout_s);
    throw DeviceError(DeviceErrorKind::kTimeout, "sim camera", "no frame within timeout");
  }
  rig_.clock_.sleep_until(t + 1.0 / rate);
  const PanTiltSample pt = rig_.pantilt_.true_position_at(t);
  const Transform T_world_camera =
      rig_.T_world_robot_ * T_robot_camera(rig_.params_.mounting, pt.pan_deg, pt.tilt_deg);
  RenderOptions options = rig_.params_.camera.render;
  options.seed = mix_seed(mix_seed(rig_.params_.seed, 0xCA3ULL), index);
  return {rig_.world_.render(rig_.params_.mounting.camera, T_world_camera, options), t};
}

// ---- SimOdometry -------------------------------------------------------------------------

OdometrySample SimOdometry::read() { return {rig_.T_odom_robot_, rig_.clock_.now_s()}; }

}  // namespace patrol::sim
