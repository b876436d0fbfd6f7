#include "core/features/scan_features.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>

#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

/// Living-room frame `n` as a laser scan: the depth sampled every 8th row and 4th column
/// (a tilting laser's density), no depth image, and a robot frame that is not the camera's.
Scan laser_like(int n, const Transform& T_robot_camera) {
  Scan s = testdata::living_room_frame(n);
  const cv::Mat depth = s.images[0].depth_m;
  s.images[0].depth_m = cv::Mat();
  s.images[0].T_robot_camera = T_robot_camera;
  s.points = PointCloud();
  for (int y = 0; y < depth.rows; y += 8) {
    for (int x = 0; x < depth.cols; x += 4) {
      const float z = depth.at<float>(y, x);
      if (z > 0.0F) {
        s.points.push_back((T_robot_camera * s.images[0].camera.unproject(x, y, z)).cast<float>());
      }
    }
  }
  return s;
}

TEST(ScanFeatures, LaserKeypointsGetTheirDepthFromTheProjectedPointsInTheRobotFrame) {
  Transform T_robot_camera = Transform::Identity();
  T_robot_camera.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T_robot_camera.translation() = Eigen::Vector3d(0.1, -0.2, 0.5);
  const Scan rgbd = testdata::living_room_frame(4);
  const ScanFeatures truth = extract_features(rgbd);  // camera frame = robot frame there
  std::printf("keypoints %zu, with RGB-D depth %zu\n", truth.size(), truth.count_with_position());
  double median_err[3] = {0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    FeatureParams p;
    p.depth.method = static_cast<DepthInterpolation>(k);
    const Scan laser = laser_like(4, T_robot_camera);
    const ScanFeatures f = extract_features(laser, p);
    ASSERT_EQ(f.size(), truth.size());  // same image, same SIFT keypoints
    std::vector<double> err;
    for (std::size_t i = 0; i < f.size(); ++i) {
      ASSERT_EQ(f.pixels[i], truth.pixels[i]);
      if (!f.has_position[i] || !truth.has_position[i]) continue;
      const Eigen::Vector3d in_camera = T_robot_camera.inverse() * f.positions[i].cast<double>();
      err.push_back((in_camera - truth.positions[i].cast<double>()).norm());
    }
    std::sort(err.begin(), err.end());
    median_err[k] = err[err.size() / 2];
    const double p90 = err[err.size() * 9 / 10];
    std::printf("method %d: %zu with position, %zu compared: median %.4f m, 90%% %.4f m\n", k,
                f.count_with_position(), err.size(), median_err[k], p90);
    // Most keypoints lie inside the laser's hull.
    EXPECT_GT(f.count_with_position(), f.size() * 7 / 10);
  }
  // Keypoints sit on corners, often on depth edges; half of them within 5 cm of the
  // RGB-D depth (median) shows the laser path and the frames are right (a frame error of
  // 0.3 rad would put them decimetres off). Asserted for the default (PLIC) and NR; MLI,
  // which blends across every edge, is reported only.
  EXPECT_LT(median_err[0], 0.05);
  EXPECT_LT(median_err[2], 0.05);
}

}  // namespace
}  // namespace patrol
