// Depth interpolation on real sensor data (issue 4, real data 2): each depth image is
// subsampled the way a tilting laser samples (every 8th row, every 4th column), and the
// held-out pixels are interpolated with NR, MLI and PLIC from the colour image.

#include <gtest/gtest.h>

#include <cstdio>

#include "core/depth/depth_interpolation.hpp"
#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

struct Errors {
  double sum[3] = {0, 0, 0};
  std::size_t n = 0;
  void add(const double e[3]) {
    for (int k = 0; k < 3; ++k) sum[k] += e[k];
    ++n;
  }
  double mae(int k) const { return n ? sum[k] / static_cast<double>(n) : 0.0; }
};

TEST(LivingRoomDepth, InterpolationErrorsOverallAndAtDepthEdges) {
  constexpr int kRowStep = 8, kColStep = 4;  // laser-like: sparse sweeps, denser along them
  constexpr int kEvalStep = 3;               // every 3rd held-out pixel, to stay fast
  Errors all, edges;
  for (int n = 1; n <= 5; ++n) {
    const Scan scan = testdata::living_room_frame(n, 8);
    const cv::Mat& depth = scan.images[0].depth_m;
    std::vector<RangePixel> readings;
    for (int y = 0; y < depth.rows; y += kRowStep) {
      for (int x = 0; x < depth.cols; x += kColStep) {
        const float z = depth.at<float>(y, x);
        if (z > 0.0F) readings.push_back({{double(x), double(y)}, double{z}});
      }
    }
    const DepthInterpolator interp(readings, scan.images[0].bgr);
    Errors frame_all, frame_edges;
    for (int y = 2; y < depth.rows - 2; y += kEvalStep) {
      for (int x = 2; x < depth.cols - 2; x += kEvalStep) {
        if (y % kRowStep == 0 && x % kColStep == 0) continue;  // a reading, not held out
        const float z = depth.at<float>(y, x);
        if (!(z > 0.0F)) continue;
        double e[3];
        bool ok = true;
        for (int k = 0; k < 3 && ok; ++k) {
          const auto est =
              interp.depth_at({double(x), double(y)}, static_cast<DepthInterpolation>(k));
          ok = est.has_value();
          if (ok) e[k] = std::abs(*est - double{z});
        }
        if (!ok) continue;
        frame_all.add(e);
        // A depth edge: the true depth within +-2 px spans more than 10% of the depth.
        float lo = z, hi = z;
        for (int dy = -2; dy <= 2; ++dy) {
          for (int dx = -2; dx <= 2; ++dx) {
            const float v = depth.at<float>(y + dy, x + dx);
            if (v > 0.0F) {
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
          }
        }
        if (hi - lo > 0.1F * z) frame_edges.add(e);
      }
    }
    std::printf(
        "frame %d: %zu px (%zu at edges): MAE NR %.4f MLI %.4f PLIC %.4f | edges NR %.4f "
        "MLI %.4f PLIC %.4f m\n",
        n, frame_all.n, frame_edges.n, frame_all.mae(0), frame_all.mae(1), frame_all.mae(2),
        frame_edges.mae(0), frame_edges.mae(1), frame_edges.mae(2));
    for (int k = 0; k < 3; ++k) {
      all.sum[k] += frame_all.sum[k];
      edges.sum[k] += frame_edges.sum[k];
    }
    all.n += frame_all.n;
    edges.n += frame_edges.n;
  }
  std::printf(
      "all frames: %zu px (%zu at edges): MAE NR %.4f MLI %.4f PLIC %.4f | edges NR %.4f "
      "MLI %.4f PLIC %.4f m\n",
      all.n, edges.n, all.mae(0), all.mae(1), all.mae(2), edges.mae(0), edges.mae(1), edges.mae(2));
  ASSERT_GT(edges.n, 1000U);
  // Measured, not asserted: NR has the lowest MAE overall (0.041 vs MLI 0.044 m), since the
  // MAE is dominated by the edge pixels, where a blend lands between two surfaces and
  // NR is at worst on the wrong one.
  // The claim of Sec. III-C: colour helps at depth edges.
  EXPECT_LT(edges.mae(2), edges.mae(1));
}

}  // namespace
}  // namespace patrol
