// colourise_scan's laser-shadow test on a hand-made rig, ray-cast here: a thin open board
// edge-on to the laser in front of a wall. The laser sees only the board's front edge and
// reaches the wall past it; the camera, off the laser by the calibration's baseline, sees
// the board's broad face where the laser sees the wall. Those wall points must not take
// the board's colour. A plain wall and floor, seen by both, keep every colour.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <optional>

#include "core/scan/colourise.hpp"

namespace patrol {
namespace {

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

enum Surface { kNothing = -1, kBoardFace = 0, kBoardSide = 1, kWall = 2, kFloor = 3 };

/// The world: the floor z = 0, the wall x = 3 and optionally an axis-aligned box.
struct World {
  std::optional<Eigen::AlignedBox3d> board;
  /// The board's face the camera looks onto (+ the axis of its normal), or 0 for none.
  int face_axis = 2;

  struct Hit {
    double t = std::numeric_limits<double>::infinity();
    Surface surface = kNothing;
  };

  Hit cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    Hit h;
    if (d.x() > 1e-12) h = {(3.0 - o.x()) / d.x(), kWall};
    if (d.z() < -1e-12 && -o.z() / d.z() < h.t) h = {-o.z() / d.z(), kFloor};
    if (board) {
      // Slabs: the entry face is the axis whose slab is entered last.
      double t0 = 0.0, t1 = h.t;
      int entry = -1;
      for (int k = 0; k < 3; ++k) {
        if (std::abs(d[k]) < 1e-12) {
          if (o[k] < board->min()[k] || o[k] > board->max()[k]) return h;
          continue;
        }
        double a = (board->min()[k] - o[k]) / d[k];
        double b = (board->max()[k] - o[k]) / d[k];
        if (a > b) std::swap(a, b);
        if (a > t0) {
          t0 = a;
          entry = k;
        }
        t1 = std::min(t1, b);
      }
      if (t0 <= t1 && entry >= 0 && t0 < h.t)
        h = {t0, entry == face_axis ? kBoardFace : kBoardSide};
    }
    return h;
  }
};

Rgb colour_of(Surface s) {
  switch (s) {
    case kBoardFace:
      return {40, 200, 60};  // the green the wall must not take
    case kBoardSide:
      return {30, 30, 200};
    case kWall:
      return {180, 180, 180};
    case kFloor:
      return {120, 100, 80};
    case kNothing:
      break;
  }
  return {0, 0, 0};
}

/// One sweep from tilt -10 (up) to +30 deg (down) in lines 0.5 deg apart, 281 beams each
/// over +-35 deg at 0.25 deg (the default rig's steps), and one image at pan 0.
RawScan record(const World& world, const Calibration& calib, double image_tilt_deg = 0.0) {
  RawScan raw;
  RawSweep sweep;
  for (int k = 0; k <= 16; ++k) sweep.pantilt.push_back({0.25 * k, 0.0, -10.0 + 10.0 * 0.25 * k});
  for (int n = 0; n <= 80; ++n) {
    LaserLine line;
    line.stamp_s = 0.05 * n;
    line.first_angle_deg = -35.0;
    line.step_deg = 0.25;
    const Transform T = T_robot_laser(calib, 0.0, -10.0 + 0.5 * n);
    for (int i = 0; i < 281; ++i) {
      const double a = rad(line.angle_deg(static_cast<std::size_t>(i)));
      const auto h =
          world.cast(T.translation(), T.linear() * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
      line.range_mm.push_back(static_cast<std::uint16_t>(std::lround(1000.0 * h.t)));
      line.no_return.push_back(NoReturn::kNone);
      line.object_id.push_back(h.surface);
    }
    sweep.lines.push_back(line);
  }
  raw.sweeps.push_back(sweep);

  const PinholeCamera& cam = calib.camera;
  const Transform T_rc = T_robot_camera(calib, 0.0, image_tilt_deg);
  cv::Mat bgr(cam.height, cam.width, CV_8UC3);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d = T_rc.linear() * cam.unproject(u, v, 1.0);
      const Rgb c = colour_of(world.cast(T_rc.translation(), d.normalized()).surface);
      bgr.at<cv::Vec3b>(v, u) = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  raw.images.push_back({bgr, 0.0, {0.0, 0.0, image_tilt_deg}});
  return raw;
}

/// What became of the wall's points, by what the camera sees along its ray to each.
struct WallCounts {
  std::size_t hidden = 0;           ///< the camera sees the board there
  std::size_t hidden_coloured = 0;  ///< of those, coloured
  std::size_t hidden_green = 0;     ///< of those, coloured with the board face's green
  std::size_t clear = 0;            ///< the camera ray to it passes nowhere near the board
  std::size_t clear_coloured = 0;
  std::size_t floor = 0;  ///< floor points in the image
  std::size_t floor_coloured = 0;
};

/// `axis` is the baseline's axis in the robot frame (camera = laser + 0.2 axis): a wall
/// point is clear when its offset from the laser along that axis is above the laser's
/// shadow of the board's edge (+0.03 m, and 3 cm of margin) or below where the camera's ray
/// grazes the board's near edge (-0.43 m, and 7 cm: the z-buffer's reach there).
WallCounts count(const World& world, const Calibration& calib, const ColouriseParams& params,
                 const Eigen::Vector3d& axis, double image_tilt_deg = 0.0) {
  const ColouriseResult r = colourise_scan(record(world, calib, image_tilt_deg), calib, params);
  const PointCloud& cloud = r.scan.points;
  const auto& ids = cloud.field(kObjectIdField)->values;
  const Transform T_rc = r.scan.images.at(0).T_robot_camera;
  const Eigen::Vector3d laser = T_robot_laser(calib, 0.0, 0.0).translation();
  WallCounts n;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d p = cloud.positions[i].cast<double>();
    if (!calib.camera.project(T_rc.inverse() * p)) continue;
    const bool coloured = cloud.is_coloured(i);
    const auto id = static_cast<int>(ids[i]);
    if (id == kFloor) {
      ++n.floor;
      n.floor_coloured += coloured ? 1 : 0;
      continue;
    }
    if (id != kWall) continue;
    const Eigen::Vector3d c = T_rc.translation();
    const World::Hit h = world.cast(c, (p - c).normalized());
    if (h.surface == kBoardFace && h.t < (p - c).norm() - 0.05) {
      ++n.hidden;
      n.hidden_coloured += coloured ? 1 : 0;
      const Rgb g = colour_of(kBoardFace);
      const Rgb& got = cloud.colours[i];
      const bool green =
          std::abs(got.r - g.r) < 30 && std::abs(got.g - g.g) < 30 && std::abs(got.b - g.b) < 30;
      n.hidden_green += coloured && green ? 1 : 0;
      continue;
    }
    const double s = axis.dot(p - laser);
    if (s > 0.06 || s < -0.50) {
      ++n.clear;
      n.clear_coloured += coloured ? 1 : 0;
    }
  }
  return n;
}

struct Rig {
  const char* name;
  Calibration calib;
  Eigen::Vector3d axis;  ///< the camera's offset from the laser, robot frame at pan 0
  World world;
};

/// The default rig (camera 0.2 m above the laser at 1.0 m) with a 2 cm board at the laser's
/// height, 1.0-1.5 m ahead: the camera looks onto its top. And a camera 0.2 m to the left
/// of the laser with a 2 cm vertical fin: the camera looks onto its left side.
std::vector<Rig> rigs() {
  Rig above{"camera above, board", Calibration{}, Eigen::Vector3d::UnitZ(), World{}};
  above.world.board =
      Eigen::AlignedBox3d(Eigen::Vector3d(1.0, -1.5, 0.99), Eigen::Vector3d(1.5, 1.5, 1.01));
  above.world.face_axis = 2;
  Rig left{"camera left, fin", Calibration{}, Eigen::Vector3d::UnitY(), World{}};
  left.calib.T_pantilt_camera = Calibration::default_T_pantilt_camera(0.0);
  left.calib.T_pantilt_camera.translation() = Eigen::Vector3d(0.0, 0.2, 0.0);
  left.world.board =
      Eigen::AlignedBox3d(Eigen::Vector3d(1.0, -0.01, 0.3), Eigen::Vector3d(1.5, 0.01, 1.7));
  left.world.face_axis = 1;
  return {above, left};
}

TEST(LaserShadow, WallSeenPastAnOpenBoardDoesNotTakeTheBoardsColour) {
  for (const Rig& rig : rigs()) {
    SCOPED_TRACE(rig.name);
    ColouriseParams off;
    off.laser_shadow = false;
    const WallCounts before = count(rig.world, rig.calib, off, rig.axis);
    const WallCounts after = count(rig.world, rig.calib, {}, rig.axis);
    // The camera sees the board's face over a band of wall 0.25 m tall (wide) at 3 m:
    // 2232 laser points (the fin: 815, its band runs along the tilt, lines 0.5 deg apart).
    ASSERT_GT(before.hidden, 500U);
    EXPECT_EQ(after.hidden, before.hidden);
    // The z-buffer alone reaches 8-16 px from the board's edge, the face spans up to
    // 58 px beyond it: most of the band took the board's green.
    EXPECT_GT(before.hidden_green, before.hidden / 2);
    EXPECT_EQ(after.hidden_coloured, 0U);
    // The wall the camera sees clear of the board keeps every colour.
    ASSERT_GT(before.clear, 9000U);
    EXPECT_EQ(before.clear_coloured, before.clear);
    EXPECT_EQ(after.clear_coloured, after.clear);
  }
}

TEST(LaserShadow, ABoardBelowTheImageStillShadowsIntoIt) {
  // Tilted 20 deg up (the camera swings back with the head), the image ends 37 px above
  // the board's front edge and shows 25 px of the board's top, where the laser sees the
  // wall. No board return lands in the image, so the z-buffer has nothing to offer and
  // only the shadow entering at the image's bottom row can refuse the wall there.
  const Rig rig = rigs().front();
  ColouriseParams off;
  off.laser_shadow = false;
  const WallCounts before = count(rig.world, rig.calib, off, rig.axis, -20.0);
  const WallCounts after = count(rig.world, rig.calib, {}, rig.axis, -20.0);
  ASSERT_GT(before.hidden, 400U);  // 522 on two of the sweep's lines
  EXPECT_EQ(before.hidden_green, before.hidden);
  EXPECT_EQ(after.hidden_coloured, 0U);
  ASSERT_GT(before.clear, 4000U);  // 4916
  EXPECT_EQ(after.clear_coloured, before.clear_coloured);
}

TEST(LaserShadow, PlainWallAndFloorKeepEveryColour) {
  for (Rig rig : rigs()) {
    SCOPED_TRACE(rig.name);
    rig.world.board.reset();
    const ColouriseResult r = colourise_scan(record(rig.world, rig.calib), rig.calib);
    ColouriseParams off;
    off.laser_shadow = false;
    const ColouriseResult r_off = colourise_scan(record(rig.world, rig.calib), rig.calib, off);
    EXPECT_EQ(r.stats.laser_shadow_refused, 0U);
    EXPECT_EQ(r.stats.coloured, r_off.stats.coloured);
    const WallCounts n = count(rig.world, rig.calib, {}, rig.axis);
    ASSERT_GT(n.floor, 1000U);  // the floor from 2.3 m to the wall
    EXPECT_EQ(n.floor_coloured, n.floor);
    EXPECT_EQ(n.clear_coloured, n.clear);
  }
}

}  // namespace
}  // namespace patrol
