#include "core/visibility/surface_samples.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <vector>

namespace patrol {
namespace {

TEST(SurfaceSamples, ACellIsOccupiedExactlyWhereAReturnFell) {
  SurfaceSamples s(0.02);
  const std::vector<Eigen::Vector3f> points{{0.011F, 0.005F, 0.019F},
                                            {0.011F, 0.006F, 0.018F},  // same cell
                                            {-0.001F, 0.0F, 0.0F},     // cell -1, 0, 0
                                            {std::numeric_limits<float>::quiet_NaN(), 0.F, 0.F}};
  s.insert(points);
  EXPECT_EQ(s.cell_count(), 2U);                      // the NaN is skipped, the duplicate merged
  EXPECT_TRUE(s.occupied({0.001F, 0.001F, 0.001F}));  // same 2 cm cell as the first
  EXPECT_TRUE(s.occupied({-0.019F, 0.019F, 0.001F}));
  EXPECT_FALSE(s.occupied({0.021F, 0.0F, 0.0F}));  // the next cell along x
  EXPECT_FALSE(s.occupied({0.0F, 0.0F, -0.001F}));
  EXPECT_FALSE(s.occupied({std::numeric_limits<float>::infinity(), 0.F, 0.F}));
  EXPECT_GT(s.memory_bytes(), 0U);
}

TEST(SurfaceSamples, RejectsAnAbsurdCell) {
  EXPECT_THROW(SurfaceSamples(0.0), std::invalid_argument);
  EXPECT_THROW(SurfaceSamples(2.0), std::invalid_argument);
}

}  // namespace
}  // namespace patrol
