// colourise_scan on a hand-made raw scan: where each line's points go (tilt interpolated
// at the line's stamp), which beams make points, and that colours are sampled bilinearly
// at the point's projection. The occlusion test and colours against a rendered world
// are checked end to end in tests/unit/hardware/acquisition.
#include "core/scan/colourise.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/core.hpp>

namespace patrol {
namespace {

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

/// A colour image whose blue and green grow linearly with u and v, so that bilinear
/// sampling at any sub-pixel position has a closed-form answer.
cv::Mat gradient_image(int w, int h) {
  cv::Mat m(h, w, CV_8UC3);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      m.at<cv::Vec3b>(v, u) = cv::Vec3b(static_cast<std::uint8_t>(std::lround(0.19 * u)),
                                        static_cast<std::uint8_t>(std::lround(0.25 * v)), 100);
    }
  }
  return m;
}

/// One sweep with the pan-tilt tilting from -10 (t = 0) to +10 deg (t = 1 s), sampled
/// 4 times, and lines at
/// t = 0.25, 0.5, 0.75 and 1.5 s (the last after the final sample); 101 beams from -50 to
/// +50 deg, all 3 m, except beam 0 (no return) and beam 1 (30 mm, inside the robot).
RawScan hand_made_scan(const Calibration& calib) {
  RawScan raw;
  RawSweep sweep;
  // Samples closer than ColouriseParams::max_pantilt_gap_s (0.5 s), on a linear tilt.
  for (double t : {0.0, 0.4, 0.8, 1.0}) sweep.pantilt.push_back({t, 0.0, -10.0 + 20.0 * t});
  for (double t : {0.25, 0.5, 0.75, 1.5}) {
    LaserLine line;
    line.stamp_s = t;
    line.first_angle_deg = -50.0;
    line.step_deg = 1.0;
    line.range_mm.assign(101, 3000);
    line.no_return.assign(101, NoReturn::kNone);
    line.range_mm[0] = 0;
    line.no_return[0] = NoReturn::kMaxRange;
    line.range_mm[1] = 30;
    sweep.lines.push_back(line);
  }
  raw.sweeps.push_back(sweep);
  RawImage image;
  image.bgr = gradient_image(calib.camera.width, calib.camera.height);
  image.pantilt = {2.0, 0.0, 0.0};
  raw.images.push_back(image);
  return raw;
}

TEST(Colourise, LinesArePlacedAtTheirInterpolatedTilt) {
  const Calibration calib;
  const ColouriseResult r = colourise_scan(hand_made_scan(calib), calib);
  EXPECT_EQ(r.stats.lines, 4U);
  EXPECT_EQ(r.stats.lines_without_tilt, 1U);  // t = 1.5 s: no sample after it
  EXPECT_EQ(r.stats.returns, 3U * 100U);      // beam 0 has none
  EXPECT_EQ(r.stats.points, 3U * 99U);        // beam 1 is closer than min_range_m
  ASSERT_EQ(r.stats.points_per_sweep.size(), 1U);
  EXPECT_EQ(r.stats.points_per_sweep[0], 297U);
  EXPECT_TRUE(r.scan.points.fields.empty());  // no ground truth in the lines
  EXPECT_TRUE(r.scan.sensor_origin.isApprox(Eigen::Vector3d(0, 0, 1)));

  // Beam 50 (a = 0) of each line: straight ahead, 3 m, at tilt -5, 0, +5 deg (positive
  // tilt looks down), from the tilt axis 1 m above the robot's origin.
  const auto& p = r.scan.points.positions;
  for (int k = 0; k < 3; ++k) {
    const double tilt = -5.0 + 5.0 * k;
    const Eigen::Vector3f expected(static_cast<float>(3.0 * std::cos(rad(tilt))), 0.0F,
                                   static_cast<float>(1.0 - 3.0 * std::sin(rad(tilt))));
    const Eigen::Vector3f got = p[99U * static_cast<std::size_t>(k) + 48U];
    EXPECT_LT((got - expected).norm(), 1e-5F) << "line " << k << ": " << got.transpose();
  }
  // Beam 100 (a = +50 deg, to the left) of the level line.
  const Eigen::Vector3f left = p[99 + 98];
  EXPECT_NEAR(left.y(), 3.0 * std::sin(rad(50.0)), 1e-5);
  EXPECT_NEAR(left.z(), 1.0, 1e-5);
}

TEST(Colourise, ColoursAreSampledBilinearlyWherePointsProject) {
  const Calibration calib;
  const ColouriseResult r = colourise_scan(hand_made_scan(calib), calib);
  const PointCloud& cloud = r.scan.points;
  ASSERT_EQ(r.scan.images.size(), 1U);
  const Transform T_camera_robot = T_robot_camera(calib, 0.0, 0.0).inverse();
  const PinholeCamera& cam = calib.camera;
  std::size_t inside = 0, outside = 0, border = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d pc = T_camera_robot * cloud.positions[i].cast<double>();
    ASSERT_GT(pc.z(), 1.0);
    const Eigen::Vector2d px(cam.fx * pc.x() / pc.z() + cam.cx, cam.fy * pc.y() / pc.z() + cam.cy);
    // The cloud holds floats: a point within 0.01 px of the image border may fall on
    // either side of it, so it is not judged.
    const double margin =
        std::min({px.x() + 0.5, cam.width - 0.5 - px.x(), px.y() + 0.5, cam.height - 0.5 - px.y()});
    if (std::abs(margin) < 0.01) {
      ++border;  // beams at +-35 deg land exactly on the border of a 70 deg image
      continue;
    }
    if (margin < 0.0) {
      ++outside;
      EXPECT_FALSE(cloud.is_coloured(i)) << i;  // outside the only image: geometry only
      continue;
    }
    ++inside;
    ASSERT_TRUE(cloud.is_coloured(i)) << i;  // every point is 3 m away: nothing occludes
    // The image holds the linear ramp rounded to levels; bilinear sampling of it and
    // rounding the result are each off by at most half a level.
    EXPECT_NEAR(cloud.colours[i].b, 0.19 * px.x(), 1.0) << i;
    EXPECT_NEAR(cloud.colours[i].g, 0.25 * px.y(), 1.0) << i;
    EXPECT_EQ(cloud.colours[i].r, 100);
  }
  // 70 deg of the 100 deg fan lands in the image (its horizontal field of view).
  EXPECT_GT(inside, 3U * 65U);
  EXPECT_LT(inside, 3U * 75U);
  EXPECT_EQ(inside + outside + border, cloud.size());
  EXPECT_GE(r.stats.coloured, inside);
  EXPECT_LE(r.stats.coloured, inside + border);
  EXPECT_EQ(r.stats.outside_images, cloud.size() - r.stats.coloured);
  EXPECT_EQ(r.stats.occluded, 0U);
}

}  // namespace
}  // namespace patrol
