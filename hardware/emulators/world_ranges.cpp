#include "hardware/emulators/world_ranges.hpp"

#include <cmath>
#include <numbers>

namespace patrol::emulators {

WorldLaserView::WorldLaserView(std::shared_ptr<const sim::World> world, WorldLaserOptions options)
    : world_(std::move(world)), options_(std::move(options)), rng_(options_.seed) {
  set_pantilt(PanTiltAngles{});
}

void WorldLaserView::set_robot_pose(const Transform& T_world_robot) {
  const std::lock_guard lock(mutex_);
  T_world_robot_ = T_world_robot;
}

void WorldLaserView::set_pantilt(PanTiltAngles angles) {
  set_pantilt([angles](const LmsScanRequest&) { return angles; });
}

void WorldLaserView::set_pantilt(PanTiltAt pantilt) {
  const std::lock_guard lock(mutex_);
  pantilt_ = std::move(pantilt);
}

std::vector<double> WorldLaserView::ranges(const LmsScanRequest& request) {
  const std::lock_guard lock(mutex_);
  const PanTiltAngles pt = pantilt_(request);
  const Transform T_world_laser =
      T_world_robot_ * T_robot_laser(options_.calibration, pt.pan_deg, pt.tilt_deg);
  const Eigen::Vector3d origin = T_world_laser.translation();
  std::normal_distribution<double> noise(0.0, options_.range_sigma_m);
  std::vector<double> out(request.count, std::nan(""));
  for (std::size_t i = 0; i < request.count; ++i) {
    // LMS angles run 0 (right) .. 180 (left), 90 ahead; the laser frame's 0 is ahead.
    const double a = (request.first_beam_deg + request.step_deg * static_cast<double>(i) - 90.0) *
                     std::numbers::pi / 180.0;
    const Eigen::Vector3d dir =
        T_world_laser.linear() * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
    const double eps = noise(rng_);
    // Camera-kind rays stop on windows, where the real beam finds no return.
    const auto hit = world_->cast(origin, dir, options_.max_range_m + 1.0, sim::RayKind::camera);
    if (!hit || hit->window) continue;
    const double r = hit->distance + eps;
    if (r > 0.0 && r <= options_.max_range_m) out[i] = r;
  }
  return out;
}

LmsRangeSource WorldLaserView::source() {
  return [this](const LmsScanRequest& r) { return ranges(r); };
}

}  // namespace patrol::emulators
