#pragma once

#include <Eigen/Core>
#include <optional>

namespace patrol {

/// A pinhole camera without distortion, in OpenCV's camera frame: x right, y down,
/// z forward along the optical axis; pixel (0, 0) is the centre of the top-left pixel.
struct PinholeCamera {
  double fx = 0.0;  ///< focal length, pixels
  double fy = 0.0;  ///< focal length, pixels
  double cx = 0.0;  ///< principal point, pixels
  double cy = 0.0;  ///< principal point, pixels
  int width = 0;    ///< image width, pixels
  int height = 0;   ///< image height, pixels

  /// The pixel a point in the camera frame images to, or nullopt when it lies behind
  /// the camera (z <= min_depth) or outside the image.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_camera,
                                         double min_depth = 1e-3) const;

  /// The point at depth z (along the optical axis, metres) seen at pixel (u, v).
  Eigen::Vector3d unproject(double u, double v, double z) const;

  bool contains(const Eigen::Vector2d& px) const {
    return px.x() >= -0.5 && px.y() >= -0.5 && px.x() < width - 0.5 && px.y() < height - 0.5;
  }

  /// A camera with the horizontal field of view `hfov_rad`, square pixels, centred.
  static PinholeCamera from_fov(int width, int height, double hfov_rad);
};

}  // namespace patrol
