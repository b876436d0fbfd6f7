#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"

namespace patrol {

/// One colour image of a scan with where it was taken from.
struct ScanImage {
  cv::Mat bgr;                                       ///< CV_8UC3, camera.width x camera.height
  PinholeCamera camera;                              ///< intrinsics of this image
  Transform T_robot_camera = Transform::Identity();  ///< camera pose in the robot frame
  double stamp_s = 0.0;                              ///< capture time, seconds
  /// Aligned depth (CV_32F, metres along the optical axis, 0 = no reading) for RGB-D
  /// scans; empty for laser scans, whose depth comes from the laser points.
  cv::Mat depth_m;
};

/// A scan ready for the method: the laser points of one stop, coloured and expressed in
/// the robot frame, with the images they were coloured from (registration needs them
/// for the visual features, Sec. III).
struct Scan {
  std::string id;
  PointCloud points;  ///< robot frame; uncoloured where no camera saw
  std::vector<ScanImage> images;
  /// Where the range sensor's rays start, in the robot frame (the pan-tilt centre for the
  /// tilting laser, the camera centre for RGB-D); visibility reasoning casts rays from it.
  Eigen::Vector3d sensor_origin = Eigen::Vector3d::Zero();
  Transform T_odom_robot = Transform::Identity();  ///< odometry at the stop
  std::optional<Transform> T_world_robot_true;     ///< ground truth, where known
};

}  // namespace patrol
