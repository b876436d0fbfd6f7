#include "core/camera/pinhole_camera.hpp"

#include <gtest/gtest.h>

#include <numbers>

namespace patrol {
namespace {

TEST(PinholeCamera, ProjectAndUnprojectAreInverse) {
  const PinholeCamera cam{500.0, 510.0, 320.0, 240.0, 640, 480};
  const Eigen::Vector3d p(0.3, -0.2, 2.5);
  const auto px = cam.project(p);
  ASSERT_TRUE(px.has_value());
  EXPECT_NEAR(px->x(), 320.0 + 500.0 * 0.3 / 2.5, 1e-12);
  EXPECT_NEAR(px->y(), 240.0 - 510.0 * 0.2 / 2.5, 1e-12);
  EXPECT_TRUE(cam.unproject(px->x(), px->y(), 2.5).isApprox(p, 1e-12));
}

TEST(PinholeCamera, RejectsPointsBehindOrOutside) {
  const PinholeCamera cam{500.0, 500.0, 320.0, 240.0, 640, 480};
  EXPECT_FALSE(cam.project({0.0, 0.0, -1.0}).has_value());
  EXPECT_FALSE(cam.project({0.0, 0.0, 0.0}).has_value());
  EXPECT_FALSE(cam.project({10.0, 0.0, 1.0}).has_value());
}

TEST(PinholeCamera, FromFovPutsImageEdgeAtHalfAngle) {
  const PinholeCamera cam = PinholeCamera::from_fov(1280, 960, std::numbers::pi / 2);
  // A ray at 45 degrees lands on the right edge of the image (pixel 1279.5 boundary).
  EXPECT_NEAR(cam.fx * 1.0 + cam.cx, 1279.5, 1e-9);
  EXPECT_DOUBLE_EQ(cam.fx, cam.fy);
}

}  // namespace
}  // namespace patrol
