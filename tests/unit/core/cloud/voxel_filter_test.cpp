#include "core/cloud/voxel_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "core/cloud/transform.hpp"

namespace patrol {
namespace {

TEST(VoxelFilter, OnePointPerVoxelAtTheCentroidWithTheMeanColourOfColouredPoints) {
  PointCloud c;
  c.push_back({0.01F, 0.01F, 0.01F}, {100, 0, 0});
  c.push_back({0.03F, 0.01F, 0.01F}, {200, 50, 0});
  c.push_back({0.02F, 0.04F, 0.01F}, {0, 0, 0}, false);  // uncoloured: no colour vote
  c.push_back({0.15F, 0.0F, 0.0F}, {0, 0, 0}, false);    // a voxel of its own, uncoloured
  c.push_back({-0.01F, 0.0F, 0.0F}, {10, 20, 30});       // negative side: another voxel
  const PointCloud v = voxel_downsample(c, 0.05);
  ASSERT_EQ(v.size(), 3U);
  ASSERT_TRUE(v.valid());
  EXPECT_NEAR(v.positions[0].x(), 0.02F, 1e-6F);
  EXPECT_NEAR(v.positions[0].y(), 0.02F, 1e-6F);
  EXPECT_EQ(v.colours[0], (Rgb{150, 25, 0}));
  EXPECT_TRUE(v.is_coloured(0));
  EXPECT_FALSE(v.is_coloured(1));
  EXPECT_EQ(v.colours[2], (Rgb{10, 20, 30}));
  EXPECT_EQ(voxel_downsample(c, 0.0).size(), c.size());
}

TEST(PoseError, TranslationAndAngleOfTheDifference) {
  const Transform truth = planar_pose(1.0, 2.0, 0.3);
  Transform est = truth * planar_pose(0.03, -0.04, 0.5 * M_PI / 180.0);
  const PoseError e = pose_error(est, truth);
  EXPECT_NEAR(e.translation_m, 0.05, 1e-12);
  EXPECT_NEAR(e.rotation_deg, 0.5, 1e-9);
  EXPECT_NEAR(rotation_angle_deg(planar_pose(0, 0, 1e-7)), 1e-7 * 180.0 / M_PI, 1e-15);
}

}  // namespace
}  // namespace patrol
