#include "core/scan/raw_scan.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace patrol {
namespace {

const std::vector<PanTiltSample> kSamples = {
    {1.0, 0.0, -40.0}, {1.1, 0.0, -39.0}, {1.3, 0.5, -35.0}, {2.0, 0.5, -35.0}};

TEST(InterpolatePanTilt, IsLinearBetweenTheTwoSamplesAroundT) {
  const auto a = interpolate_pantilt(kSamples, 1.05);
  ASSERT_TRUE(a.has_value());
  EXPECT_DOUBLE_EQ(a->stamp_s, 1.05);
  EXPECT_NEAR(a->tilt_deg, -39.5, 1e-12);
  EXPECT_NEAR(a->pan_deg, 0.0, 1e-12);
  const auto b = interpolate_pantilt(kSamples, 1.25);  // 3/4 of the way from 1.1 to 1.3
  ASSERT_TRUE(b.has_value());
  EXPECT_NEAR(b->tilt_deg, -39.0 + 0.75 * 4.0, 1e-12);
  EXPECT_NEAR(b->pan_deg, 0.75 * 0.5, 1e-12);
  const auto exact = interpolate_pantilt(kSamples, 1.1);  // on a sample: that sample
  ASSERT_TRUE(exact.has_value());
  EXPECT_NEAR(exact->tilt_deg, -39.0, 1e-12);
}

TEST(InterpolatePanTilt, RefusesToGuessOutsideTheSamplesOrAcrossAGap) {
  EXPECT_FALSE(interpolate_pantilt(kSamples, 0.99).has_value());
  EXPECT_FALSE(interpolate_pantilt(kSamples, 2.01).has_value());
  EXPECT_FALSE(interpolate_pantilt({}, 1.0).has_value());
  // Within the extrapolation margin the nearest sample stands in.
  const auto before = interpolate_pantilt(kSamples, 0.99, 0.02);
  ASSERT_TRUE(before.has_value());
  EXPECT_DOUBLE_EQ(before->tilt_deg, -40.0);
  EXPECT_DOUBLE_EQ(before->stamp_s, 0.99);
  // 1.3 .. 2.0 is a 0.7 s gap: with max_gap 0.5 s the unit's motion there is unknown.
  EXPECT_FALSE(interpolate_pantilt(kSamples, 1.5, 0.0, 0.5).has_value());
  EXPECT_TRUE(interpolate_pantilt(kSamples, 1.2, 0.0, 0.5).has_value());
}

TEST(LaserLine, ValidWhenReasonsAndRangesAgree) {
  LaserLine line;
  line.step_deg = 0.5;
  line.range_mm = {1000, 0, 2500};
  line.no_return = {NoReturn::kNone, NoReturn::kMaxRange, NoReturn::kNone};
  EXPECT_TRUE(line.valid());
  EXPECT_DOUBLE_EQ(line.angle_deg(2), 1.0);
  line.object_id = {1, -1};  // ground truth of the wrong length
  EXPECT_FALSE(line.valid());
  line.object_id = {1, -1, 2};
  EXPECT_TRUE(line.valid());
  line.no_return[1] = NoReturn::kNone;  // "valid" beam without a range
  EXPECT_FALSE(line.valid());
  line.no_return[1] = static_cast<NoReturn>(kNoReturnLast + 1);
  EXPECT_FALSE(line.valid());
  line.no_return[1] = NoReturn::kDazzled;
  line.step_deg = 0.0;
  EXPECT_FALSE(line.valid());
}

}  // namespace
}  // namespace patrol
