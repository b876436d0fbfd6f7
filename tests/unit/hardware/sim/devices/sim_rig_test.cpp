// The simulated LMS 200, camera and odometry against closed-form answers in the box room
// (tests/unit/hardware/box_room.hpp) and against their models' statistics.
#include "hardware/sim/devices/sim_rig.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"
#include "tests/unit/hardware/box_room.hpp"

namespace patrol::sim {
namespace {
using nlohmann::json;

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

World box_world(const json& extra = json::array()) {
  return build_world(parse_scene(test::box_room(extra), "box"), "reference");
}

/// Range from (0, 0) to the walls of the box room along a horizontal ray at angle `a`.
double room_range(double a_rad) {
  const double c = std::abs(std::cos(a_rad));
  const double s = std::abs(std::sin(a_rad));
  return std::min(c > 1e-12 ? 3.0 / c : 1e9, s > 1e-12 ? 2.0 / s : 1e9);
}

struct Mode {
  double fov_deg;
  double step_deg;
  int beams;
  double line_rate_hz;
};

TEST(SimLaser, HasTheLms200ModesAndTiming) {
  // LMS 200: the mirror turns at 75 Hz; 0.5 and 0.25 deg interlace 2 and 4 turns.
  const World world = box_world();
  for (const Mode& m :
       {Mode{100, 0.25, 401, 18.75}, Mode{100, 0.5, 201, 37.5}, Mode{100, 1.0, 101, 75.0},
        Mode{180, 0.5, 361, 37.5}, Mode{180, 1.0, 181, 75.0}}) {
    SCOPED_TRACE(std::to_string(m.fov_deg) + " deg at " + std::to_string(m.step_deg));
    SimRigParams p;
    p.laser.fov_deg = m.fov_deg;
    p.laser.step_deg = m.step_deg;
    SimRig rig(world, p);
    rig.teleport(Transform::Identity());
    const LaserScannerInfo info = rig.laser().info();
    EXPECT_EQ(info.beams, m.beams);
    EXPECT_DOUBLE_EQ(info.line_rate_hz, m.line_rate_hz);
    EXPECT_DOUBLE_EQ(info.first_angle_deg, -0.5 * m.fov_deg);
    EXPECT_DOUBLE_EQ(info.max_range_m, 8.0);

    rig.clock().sleep_for(0.3);
    const double t_start = rig.clock().now_s();
    rig.laser().start();
    double previous = 0.0;
    for (int k = 0; k < 20; ++k) {
      const LaserLine line = rig.laser().read_line(1.0);
      ASSERT_EQ(line.size(), static_cast<std::size_t>(m.beams));
      ASSERT_TRUE(line.valid());
      // Lines are stamped on the simulated clock, which the read advanced to them.
      EXPECT_DOUBLE_EQ(rig.clock().now_s(), line.stamp_s);
      if (k == 0) {
        EXPECT_GT(line.stamp_s, t_start);  // never a line measured before start()
        EXPECT_LE(line.stamp_s, t_start + 1.0 / m.line_rate_hz + 1e-12);
      } else {
        EXPECT_NEAR(line.stamp_s - previous, 1.0 / m.line_rate_hz, 1e-9);
      }
      previous = line.stamp_s;
    }
  }
  // 180 deg has no 0.25 deg mode on the LMS 200.
  SimRigParams bad;
  bad.laser.fov_deg = 180.0;
  bad.laser.step_deg = 0.25;
  EXPECT_THROW({ const SimRig rig(world, bad); }, std::invalid_argument);
  bad.laser.fov_deg = 90.0;
  bad.laser.step_deg = 0.5;
  EXPECT_THROW({ const SimRig rig(world, bad); }, std::invalid_argument);
}

TEST(SimLaser, RangesMatchTheRoomWithOneCentimetreNoise) {
  const World world = box_world();
  SimRigParams p;
  p.laser.fov_deg = 180.0;
  p.laser.step_deg = 0.5;
  SimRig rig(world, p);
  rig.teleport(Transform::Identity());  // laser 1 m up, level, looking along +x
  rig.laser().start();
  double sum = 0.0;
  double sum2 = 0.0;
  std::size_t n = 0;
  for (int k = 0; k < 40; ++k) {
    const LaserLine line = rig.laser().read_line(1.0);
    for (std::size_t i = 0; i < line.size(); ++i) {
      ASSERT_EQ(line.no_return[i], NoReturn::kNone) << i;  // every beam meets a wall < 8 m
      const double a = rad(line.angle_deg(i));
      const double err = 1e-3 * line.range_mm[i] - room_range(a);
      // 6 sigma of 1 cm plus the 0.5 mm rounding to millimetres.
      ASSERT_LT(std::abs(err), 0.0605) << "beam " << i;
      // Beam 90 deg left (a = +90) hits the north wall: angles are counter-clockwise.
      const std::string& hit = world.object_name(line.object_id[i]);
      if (std::abs(a) < std::atan2(2.0, 3.0) - 0.01) {
        EXPECT_EQ(hit, "wall_east");
      }
      if (a > std::atan2(2.0, 3.0) + 0.01) {
        EXPECT_EQ(hit, "wall_north");
      }
      if (a < -std::atan2(2.0, 3.0) - 0.01) {
        EXPECT_EQ(hit, "wall_south");
      }
      sum += err;
      sum2 += err * err;
      ++n;
    }
  }
  ASSERT_EQ(n, 40U * 361U);
  const double mean = sum / static_cast<double>(n);
  const double sd = std::sqrt(sum2 / static_cast<double>(n) - mean * mean);
  // 14440 draws: the mean's standard error is 0.08 mm, the deviation's 0.6 %; the bounds
  // are 5 standard errors (rounding to mm adds 0.3 mm in quadrature, 0.04 % of sigma).
  EXPECT_LT(std::abs(mean), 0.0004);
  EXPECT_NEAR(sd, 0.010, 0.0003);
}

TEST(SimLaser, NoReturnBeyondEightMetresNorOnWindows) {
  // A long hall (x up to 12 m) with a near wall at 7.9 m, a far one at 8.1 m and a window
  // pane in front of the near wall, all seen by a level laser at (0, 0, 1).
  const json hall = json::parse(R"([
    {"name": "near", "material": "wall", "primitives": [{"type": "quad", "centre": [7.9, 0.0, 1.0], "size": [1.0, 1.0], "normal": [-1, 0, 0]}]},
    {"name": "far", "material": "wall", "primitives": [{"type": "quad", "centre": [8.1, 1.5, 1.0], "size": [1.0, 1.0], "normal": [-1, 0, 0]}]},
    {"name": "pane", "material": "glass", "window": true, "primitives": [{"type": "quad", "centre": [3.0, -1.0, 1.0], "size": [0.6, 1.0], "normal": [-1, 0, 0]}]}
  ])");
  json doc = test::box_room();
  doc["objects"] = hall;
  const World world = build_world(parse_scene(doc, "hall"), "reference");
  SimRig rig(world, {});  // 100 deg at 0.25 deg
  rig.teleport(Transform::Identity());
  rig.laser().start();
  const LaserLine line = rig.laser().read_line(1.0);
  std::size_t near = 0, far = 0, pane = 0, nothing = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const double a = rad(line.angle_deg(i));
    const double y_near = 7.9 * std::tan(a);
    const double y_pane = 3.0 * std::tan(a);
    if (std::abs(y_near) < 0.49) {  // on the near wall, inside its edges
      ++near;
      ASSERT_EQ(line.no_return[i], NoReturn::kNone) << i;
      EXPECT_NEAR(1e-3 * line.range_mm[i], 7.9 / std::cos(a), 0.0605);
      EXPECT_EQ(world.object_name(line.object_id[i]), "near");
    } else if (y_near > 1.02 && y_near < 1.98) {  // the far wall, 8.1+ m away
      ++far;
      EXPECT_EQ(line.no_return[i], NoReturn::kMaxRange) << i;
      EXPECT_EQ(line.range_mm[i], 0);
      EXPECT_EQ(line.object_id[i], -1);             // nothing within the measuring range
    } else if (y_pane < -0.71 && y_pane > -1.29) {  // through the window pane
      ++pane;
      EXPECT_EQ(line.no_return[i], NoReturn::kMaxRange) << i;
      EXPECT_EQ(line.range_mm[i], 0);
      EXPECT_EQ(world.object_name(line.object_id[i]), "pane");  // ground truth says why
    } else if (y_near > 0.51 && y_near < 0.98) {
      ++nothing;
      EXPECT_EQ(line.no_return[i], NoReturn::kMaxRange) << i;
    }
  }
  EXPECT_GT(near, 20U);
  EXPECT_GT(far, 20U);
  EXPECT_GT(pane, 20U);
  EXPECT_GT(nothing, 10U);
}

TEST(SimLaser, NoiseIsSeeded) {
  const World world = box_world();
  auto first_line = [&](std::uint64_t seed) {
    SimRigParams p;
    p.seed = seed;
    SimRig rig(world, p);
    rig.teleport(Transform::Identity());
    rig.laser().start();
    return rig.laser().read_line(1.0);
  };
  const LaserLine a = first_line(7);
  const LaserLine b = first_line(7);
  const LaserLine c = first_line(8);
  EXPECT_EQ(a.range_mm, b.range_mm);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differ += a.range_mm[i] != c.range_mm[i];
  // With 1 cm noise two seeds agree to the millimetre on a beam with probability ~3 %.
  EXPECT_GT(differ, a.size() * 9 / 10);
}

TEST(SimCamera, IsA1280x960CameraMounted20CentimetresAboveTheLaser) {
  // A red square on the east wall at the laser's height, straight ahead of the laser.
  const World world = box_world(json::parse(R"([{"name": "marker", "material": "red",
    "primitives": [{"type": "quad", "centre": [2.99, 0.0, 1.0], "size": [0.1, 0.1], "normal": [-1, 0, 0]}]}])"));
  SimRig rig(world, {});
  rig.teleport(Transform::Identity());
  EXPECT_EQ(rig.camera().width(), 1280);
  EXPECT_EQ(rig.camera().height(), 960);
  const Calibration& calib = rig.params().mounting;
  for (double pan : {0.0, 30.0}) {
    for (double tilt : {-20.0, 0.0}) {
      const Eigen::Vector3d laser = T_robot_laser(calib, pan, tilt).translation();
      const Eigen::Vector3d camera = T_robot_camera(calib, pan, tilt).translation();
      EXPECT_NEAR((camera - laser).norm(), 0.2, 1e-12);  // paper Sec. VI-A
    }
  }

  const PinholeCamera& cam = calib.camera;
  for (double pan : {0.0, 30.0}) {
    SCOPED_TRACE("pan " + std::to_string(pan));
    rig.pantilt().move_to_and_wait(pan, 0.0, 10.0);
    const double before = rig.clock().now_s();
    const CameraFrame f = rig.camera().grab(1.0);
    ASSERT_EQ(f.bgr.cols, 1280);
    ASSERT_EQ(f.bgr.rows, 960);
    // Exposed after the call (never a stale frame), at the 15 Hz frame clock.
    EXPECT_GT(f.stamp_s, before);
    EXPECT_NEAR(f.stamp_s * 15.0, std::round(f.stamp_s * 15.0), 1e-9);
    // Centroid of the marker's pixels.
    cv::Mat red;
    cv::inRange(f.bgr, cv::Scalar(0, 0, 150), cv::Scalar(80, 80, 255), red);
    const cv::Moments mo = cv::moments(red, true);
    ASSERT_GT(mo.m00, 100.0);
    const double u = mo.m10 / mo.m00;
    const double v = mo.m01 / mo.m00;
    // The camera sits 0.2 m above the laser: the marker at the laser's height appears
    // fy * 0.2 / depth below the centre; a pan of +30 deg (left) puts it fx tan 30 to
    // the right. One pixel: the marker's area is about 1000 px, so its centroid is
    // better than that even with its boundary pixels split by noise.
    const double depth = 2.99 * std::cos(rad(pan));
    EXPECT_NEAR(u, cam.cx + cam.fx * std::tan(rad(pan)), 1.0);
    EXPECT_NEAR(v, cam.cy + cam.fy * 0.2 / depth, 1.0);
  }
}

TEST(SimOdometry, WithoutDriftItIntegratesTheTrueMotion) {
  const World world = box_world();
  SimRigParams p;
  p.odometry = {0.0, 0.0, 0.0};
  SimRig rig(world, p);
  const Transform start = planar_pose(1.0, -0.5, 0.3);
  rig.teleport(start);
  EXPECT_TRUE(rig.odometry().read().T_odom_robot.isApprox(Transform::Identity(), 1e-12));
  const Transform there = planar_pose(-0.7, 1.2, -1.1);
  rig.teleport(there);
  const Transform expected = start.inverse() * there;
  EXPECT_TRUE(rig.odometry().read().T_odom_robot.isApprox(expected, 1e-12));
}

TEST(SimOdometry, DriftGrowsWithTheDistanceAsConfigured) {
  // 1 m straight ahead, 1000 seeds: the error's spread must be the model's 2 % of the
  // distance across and along, and 0.005 rad/m in heading.
  const World world = box_world();
  constexpr int kSeeds = 1000;
  double sx = 0.0, sy = 0.0, syaw = 0.0;
  for (int s = 0; s < kSeeds; ++s) {
    SimRigParams p;
    p.seed = static_cast<std::uint64_t>(s) + 1;
    SimRig rig(world, p);
    rig.teleport(Transform::Identity());
    rig.teleport(planar_pose(1.0, 0.0, 0.0));
    const Transform& T = rig.odometry_pose();
    const double yaw = std::atan2(T.linear()(1, 0), T.linear()(0, 0));
    sx += std::pow(T.translation().x() - 1.0, 2);
    sy += std::pow(T.translation().y(), 2);
    syaw += yaw * yaw;
  }
  // The standard error of a deviation from 1000 draws is 2.2 %; the bounds are 5 of it.
  EXPECT_NEAR(std::sqrt(sx / kSeeds), 0.02, 0.02 * 0.11);
  EXPECT_NEAR(std::sqrt(sy / kSeeds), 0.02, 0.02 * 0.11);
  EXPECT_NEAR(std::sqrt(syaw / kSeeds), 0.005, 0.005 * 0.11);
}

}  // namespace
}  // namespace patrol::sim
