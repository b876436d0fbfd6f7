#include "core/scan/calibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace patrol {
namespace {

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

// The conventions every other part relies on (paper Sec. VI-B: tilt -40 looks up, +30
// down; pan + turns left), checked on where the laser's central beam points.
TEST(Calibration, PositiveTiltLooksDownAndPositivePanTurnsLeft) {
  const Calibration calib;  // laser on the tilt axis, 1 m above the robot's origin
  const Eigen::Vector3d beam(1.0, 0.0, 0.0);
  const Eigen::Vector3d down = T_robot_laser(calib, 0.0, 30.0).linear() * beam;
  EXPECT_NEAR(down.z(), -std::sin(rad(30.0)), 1e-12);
  EXPECT_NEAR(down.x(), std::cos(rad(30.0)), 1e-12);
  const Eigen::Vector3d up = T_robot_laser(calib, 0.0, -40.0).linear() * beam;
  EXPECT_NEAR(up.z(), std::sin(rad(40.0)), 1e-12);
  const Eigen::Vector3d left = T_robot_laser(calib, 60.0, 0.0).linear() * beam;
  EXPECT_NEAR(left.y(), std::sin(rad(60.0)), 1e-12);
  EXPECT_NEAR(left.x(), std::cos(rad(60.0)), 1e-12);
  EXPECT_NEAR(T_robot_laser(calib, 45.0, 20.0).translation().z(), 1.0, 1e-12);
}

TEST(Calibration, DefaultCameraIs1280x960Looking20CentimetresAboveTheLaser) {
  const Calibration calib;
  EXPECT_EQ(calib.camera.width, 1280);
  EXPECT_EQ(calib.camera.height, 960);
  EXPECT_NEAR(2.0 * std::atan(0.5 * calib.camera.width / calib.camera.fx), rad(70.0), 1e-12);
  for (double pan : {-90.0, 0.0, 60.0}) {
    for (double tilt : {-40.0, -5.0, 30.0}) {
      const Transform L = T_robot_laser(calib, pan, tilt);
      const Transform C = T_robot_camera(calib, pan, tilt);
      // 0.2 m apart along the head's up axis (paper Sec. VI-A), optical axis = central beam.
      EXPECT_NEAR((C.translation() - L.translation()).norm(), 0.2, 1e-12);
      EXPECT_TRUE((C.linear().col(2) - L.linear().col(0)).isZero(1e-12));  // z_cam = x_laser
      EXPECT_TRUE((C.linear().col(0) + L.linear().col(1)).isZero(1e-12));  // x_cam = -y_laser
      EXPECT_TRUE((C.translation() - L.translation() - 0.2 * L.linear().col(2)).isZero(1e-12));
    }
  }
}

}  // namespace
}  // namespace patrol
