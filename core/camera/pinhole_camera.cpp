#include "core/camera/pinhole_camera.hpp"

#include <cmath>

namespace patrol {

std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& p_camera,
                                                      double min_depth) const {
  if (p_camera.z() <= min_depth) return std::nullopt;
  const Eigen::Vector2d px(fx * p_camera.x() / p_camera.z() + cx,
                           fy * p_camera.y() / p_camera.z() + cy);
  if (!contains(px)) return std::nullopt;
  return px;
}

Eigen::Vector3d PinholeCamera::unproject(double u, double v, double z) const {
  return {(u - cx) / fx * z, (v - cy) / fy * z, z};
}

PinholeCamera PinholeCamera::from_fov(int width, int height, double hfov_rad) {
  const double f = 0.5 * width / std::tan(0.5 * hfov_rad);
  return {f, f, 0.5 * (width - 1), 0.5 * (height - 1), width, height};
}

}  // namespace patrol
