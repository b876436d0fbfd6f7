#include "core/depth/depth_interpolation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/core.hpp>

namespace patrol {
namespace {

/// Readings on a regular grid with a small deterministic jitter (a laser never lands
/// on a perfect lattice, and a perfect one makes Voronoi vertices degenerate).
std::vector<RangePixel> grid_readings(int w, int h, int step_x, int step_y, const auto& depth_of) {
  std::vector<RangePixel> out;
  for (int y = 0; y < h; y += step_y) {
    for (int x = 0; x < w; x += step_x) {
      const double jx = 0.3 * std::sin(0.7 * x + 1.3 * y);
      const double jy = 0.3 * std::cos(1.1 * x - 0.4 * y);
      const Eigen::Vector2d px(x + jx, y + jy);
      out.push_back({px, depth_of(px)});
    }
  }
  return out;
}

TEST(DepthInterpolation, NaturalNeighbourReproducesLinearDepthExactly) {
  // Sibson's interpolant has linear precision: a planar-in-pixels depth is reproduced
  // exactly, which checks the stolen areas (any error in them breaks it).
  const auto depth = [](const Eigen::Vector2d& p) { return 2.0 + 0.01 * p.x() - 0.02 * p.y(); };
  const DepthInterpolator interp(grid_readings(120, 90, 8, 6, depth), cv::Mat());
  int tested = 0;
  for (double y = 10.25; y < 80.0; y += 3.7) {
    for (double x = 10.5; x < 110.0; x += 4.3) {
      const auto z = interp.depth_at({x, y}, DepthInterpolation::kNaturalNeighbour);
      ASSERT_TRUE(z.has_value()) << x << "," << y;
      EXPECT_NEAR(*z, depth({x, y}), 1e-9);  // float round-off only
      ++tested;
    }
  }
  EXPECT_GT(tested, 400);
  const auto nn = interp.natural_neighbours({50.3, 40.7});
  EXPECT_GE(nn.size(), 3U);
}

TEST(DepthInterpolation, NoDepthOutsideTheHullOrAcrossAGap) {
  std::vector<RangePixel> r;
  for (int y = 0; y <= 40; y += 4) {
    for (int x = 0; x <= 40; x += 4) {
      if (x >= 12 && x <= 28 && y >= 12 && y <= 28) continue;  // a hole 24 px wide
      r.push_back({{x + 0.01 * y, y + 0.01 * x}, 1.0});
    }
  }
  // On the 4 px lattice a pixel's cell reaches ~2.8 px from it; in the hole's centre
  // it reaches ~6 px (half the gap), so a 5 px support radius separates the two.
  DepthInterpolationParams p;
  p.max_support_radius_px = 5.0;
  const DepthInterpolator interp(r, cv::Mat(), p);
  EXPECT_TRUE(interp.depth_at({6.1, 6.2}, DepthInterpolation::kNearest).has_value());
  EXPECT_FALSE(interp.depth_at({-3.0, 20.0}, DepthInterpolation::kNearest).has_value());
  EXPECT_FALSE(interp.depth_at({20.0, 20.0}, DepthInterpolation::kNaturalNeighbour).has_value());
  EXPECT_FALSE(interp.depth_at({45.0, 45.0}, DepthInterpolation::kNaturalNeighbour).has_value());
}

TEST(DepthInterpolation, NearestTakesTheNearestReading) {
  const std::vector<RangePixel> r{{{0, 0}, 1.0}, {{10, 0}, 2.0}, {{0, 10}, 3.0}, {{10, 10}, 4.0}};
  DepthInterpolationParams p;
  p.max_support_radius_px = 20.0;
  const DepthInterpolator interp(r, cv::Mat(), p);
  EXPECT_DOUBLE_EQ(*interp.depth_at({8.0, 7.0}, DepthInterpolation::kNearest), 4.0);
  EXPECT_DOUBLE_EQ(*interp.depth_at({2.0, 7.0}, DepthInterpolation::kNearest), 3.0);
  EXPECT_DOUBLE_EQ(*interp.depth_at({10.0, 0.0}, DepthInterpolation::kNearest), 2.0);
}

TEST(DepthInterpolation, PlicFollowsAColourEdgeThatIsADepthEdge) {
  // A foreground (1 m, reddish) against a background (3 m, bluish) with the boundary a
  // slanted line, with pixel noise of 3 units so the colour test is not trivially exact.
  const int w = 160, h = 120;
  const auto fg = [](double x, double y) { return x < 70.0 + 0.3 * y; };
  cv::Mat bgr(h, w, CV_8UC3);
  cv::RNG rng(7);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const bool f = fg(x, y);
      const auto n = [&]() { return rng.gaussian(3.0); };
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(cv::saturate_cast<uchar>((f ? 40 : 200) + n()),
                                          cv::saturate_cast<uchar>((f ? 60 : 120) + n()),
                                          cv::saturate_cast<uchar>((f ? 210 : 50) + n()));
    }
  }
  const auto depth = [&](const Eigen::Vector2d& p) { return fg(p.x(), p.y()) ? 1.0 : 3.0; };
  const DepthInterpolator interp(grid_readings(w, h, 4, 8, depth), bgr);
  double err_mli = 0.0, err_plic = 0.0, err_nr = 0.0;
  int n = 0;
  for (int y = 10; y < h - 10; ++y) {
    for (int x = 10; x < w - 10; ++x) {
      if (std::abs(x - (70.0 + 0.3 * y)) > 6.0) continue;  // the band around the edge
      const Eigen::Vector2d p(x, y);
      const auto a = interp.depth_at(p, DepthInterpolation::kNaturalNeighbour);
      const auto b = interp.depth_at(p, DepthInterpolation::kPlic);
      const auto c = interp.depth_at(p, DepthInterpolation::kNearest);
      ASSERT_TRUE(a && b && c);
      err_mli += std::abs(*a - depth(p));
      err_plic += std::abs(*b - depth(p));
      err_nr += std::abs(*c - depth(p));
      ++n;
    }
  }
  err_mli /= n;
  err_plic /= n;
  err_nr /= n;
  RecordProperty("mae_mli", std::to_string(err_mli));
  RecordProperty("mae_plic", std::to_string(err_plic));
  std::printf("edge band MAE: NR %.4f MLI %.4f PLIC %.4f m over %d px\n", err_nr, err_mli, err_plic,
              n);
  // MLI blends across the edge: with a 2 m step it errs by tens of cm in the band. PLIC's
  // colour weight (difference ~200 units against a 3-unit noise) suppresses the neighbours
  // across the edge: we require at least 5x lower error, and lower than NR.
  EXPECT_GT(err_mli, 0.2);
  EXPECT_LT(err_plic, 0.2 * err_mli);
  EXPECT_LT(err_plic, err_nr);
}

}  // namespace
}  // namespace patrol
