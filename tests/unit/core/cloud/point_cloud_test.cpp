#include "core/cloud/point_cloud.hpp"

#include <gtest/gtest.h>

#include <numbers>

#include "core/cloud/transform.hpp"

namespace patrol {
namespace {

PointCloud three_coloured_points() {
  PointCloud c;
  c.push_back({0, 0, 0}, {10, 20, 30});
  c.push_back({1, 0, 0}, {40, 50, 60}, false);
  c.push_back({0, 2, 0}, {70, 80, 90});
  c.add_field("score", 0.5F).values[2] = 0.9F;
  return c;
}

TEST(PointCloud, KeepsArraysInStep) {
  PointCloud c = three_coloured_points();
  ASSERT_TRUE(c.valid());
  EXPECT_EQ(c.size(), 3U);
  EXPECT_TRUE(c.is_coloured(0));
  EXPECT_FALSE(c.is_coloured(1));
  EXPECT_FLOAT_EQ(c.field("score")->values[0], 0.5F);
  EXPECT_EQ(c.field("missing"), nullptr);
  c.colour_valid.pop_back();
  EXPECT_FALSE(c.valid());
}

TEST(PointCloud, AddFieldReturnsExistingField) {
  PointCloud c = three_coloured_points();
  ScalarField& f = c.add_field("score", 7.0F);
  EXPECT_FLOAT_EQ(f.values[2], 0.9F);
  EXPECT_EQ(c.fields.size(), 1U);
}

TEST(PointCloud, SelectCarriesEveryAttribute) {
  const PointCloud c = three_coloured_points();
  const std::vector<std::size_t> idx{2, 1};
  const PointCloud s = c.select(idx);
  ASSERT_TRUE(s.valid());
  ASSERT_EQ(s.size(), 2U);
  EXPECT_FLOAT_EQ(s.positions[0].y(), 2.0F);
  EXPECT_EQ(s.colours[0], (Rgb{70, 80, 90}));
  EXPECT_FALSE(s.is_coloured(1));
  EXPECT_FLOAT_EQ(s.field("score")->values[0], 0.9F);
}

TEST(PointCloud, AppendRefusesMismatchedAttributes) {
  PointCloud a = three_coloured_points();
  a.append(three_coloured_points());
  EXPECT_EQ(a.size(), 6U);
  EXPECT_TRUE(a.valid());
  PointCloud plain;
  plain.push_back({1, 1, 1});
  EXPECT_THROW(a.append(plain), std::invalid_argument);
}

TEST(Transform, PlanarPoseRotatesAboutZ) {
  PointCloud c;
  c.push_back({1, 0, 0.5F});
  const Transform T_map_robot = planar_pose(2.0, 3.0, std::numbers::pi / 2);
  const PointCloud m = transformed(c, T_map_robot);
  EXPECT_NEAR(m.positions[0].x(), 2.0F, 1e-6F);
  EXPECT_NEAR(m.positions[0].y(), 4.0F, 1e-6F);
  EXPECT_NEAR(m.positions[0].z(), 0.5F, 1e-6F);
}

}  // namespace
}  // namespace patrol
