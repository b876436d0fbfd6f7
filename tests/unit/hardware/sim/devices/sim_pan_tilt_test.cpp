#include "hardware/sim/devices/sim_pan_tilt.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

#include "hardware/devices/device_error.hpp"

namespace patrol::sim {
namespace {

// Times below are closed-form trapezoid profiles: a move of d degrees at speed v and
// acceleration a takes 2 v / a + (d - v^2 / a) / v when it reaches v.
constexpr double kExact = 1e-9;  // simulated time is exact arithmetic, up to rounding

TEST(SimPanTilt, SpeedsAreClampedToTheUnitsLimits) {
  SimClock clock;
  PanTiltModel model;  // 60 deg/s, 200 deg/s^2
  SimPanTilt pt(clock, model);
  pt.set_speed(1000.0, 1000.0);  // the device clamps, as a real unit does
  pt.move_to(60.0, 0.0);
  // v = 60, a = 200: 0.3 s ramps covering 9 deg each, 42 deg at 60 deg/s: 1.3 s.
  EXPECT_NEAR(pt.move_end_s(), 1.3, kExact);
  EXPECT_TRUE(pt.moving());
  pt.wait(10.0);
  EXPECT_NEAR(clock.now_s(), 1.3, kExact);
  EXPECT_FALSE(pt.moving());
  EXPECT_NEAR(pt.true_position_at(clock.now_s()).pan_deg, 60.0, kExact);
}

TEST(SimPanTilt, ASlowSweepFollowsItsTrapezoid) {
  SimClock clock;
  SimPanTilt pt(clock, PanTiltModel{});
  pt.set_speed(60.0, 60.0);
  pt.move_to_and_wait(0.0, -40.0, 10.0);
  const double t0 = clock.now_s();
  pt.set_speed(60.0, 10.0);
  pt.move_to(0.0, 30.0);
  // v = 10, a = 200: 0.05 s ramps of 0.25 deg, 69.5 deg at 10 deg/s: 7.05 s.
  EXPECT_NEAR(pt.move_end_s() - t0, 7.05, kExact);
  // Mid-cruise, 3.5 s in: 0.25 deg of ramp + 10 deg/s for 3.45 s.
  EXPECT_NEAR(pt.true_position_at(t0 + 3.5).tilt_deg, -40.0 + 0.25 + 34.5, kExact);
  // During the ramp the unit is slower than commanded: 0.02 s in it has moved a t^2 / 2.
  EXPECT_NEAR(pt.true_position_at(t0 + 0.02).tilt_deg, -40.0 + 0.5 * 200.0 * 0.02 * 0.02, kExact);
  EXPECT_NEAR(pt.true_position_at(t0 + 3.5).pan_deg, 0.0, kExact);  // pan stays
}

TEST(SimPanTilt, PositionQueriesTakeTimeAndAreStampedAtTheirMiddle) {
  SimClock clock(5.0);
  PanTiltModel model;
  model.query_s = 0.02;
  model.resolution_deg = 0.01;
  SimPanTilt pt(clock, model);
  pt.set_speed(10.0, 10.0);
  pt.move_to(0.0, 30.0);
  clock.sleep_for(1.0);
  const PanTiltSample s = pt.position();
  EXPECT_NEAR(clock.now_s(), 6.02, kExact);  // the serial round trip took 20 ms
  EXPECT_NEAR(s.stamp_s, 6.01, kExact);
  const double truth = pt.true_position_at(6.01).tilt_deg;
  EXPECT_NEAR(s.tilt_deg, truth, 0.005 + kExact);  // rounded to the 0.01 deg resolution
  EXPECT_NEAR(s.tilt_deg * 100.0, std::round(s.tilt_deg * 100.0), 1e-6);
  EXPECT_EQ(pt.queries(), 1U);
}

TEST(SimPanTilt, CommandsOutsideTheLimitsAreRefused) {
  SimClock clock;
  SimPanTilt pt(clock, PanTiltModel{});  // tilt -47..31, pan -170..170
  EXPECT_THROW(pt.move_to(0.0, 35.0), std::invalid_argument);
  EXPECT_THROW(pt.move_to(-171.0, 0.0), std::invalid_argument);
  EXPECT_THROW(pt.set_speed(0.0, 10.0), std::invalid_argument);
  EXPECT_NO_THROW(pt.move_to(170.0, 31.0));
}

TEST(SimPanTilt, WaitTimesOutAndHaltStopsWhereTheUnitIs) {
  SimClock clock;
  SimPanTilt pt(clock, PanTiltModel{});
  pt.set_speed(10.0, 10.0);
  pt.move_to(90.0, 0.0);  // ~9 s
  try {
    pt.wait(2.0);
    FAIL() << "no timeout";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
  }
  EXPECT_NEAR(clock.now_s(), 2.0, kExact);  // the wait used up its timeout
  const double here = pt.true_position_at(2.0).pan_deg;
  EXPECT_NEAR(here, 0.25 + 10.0 * 1.95, kExact);
  pt.halt();
  EXPECT_FALSE(pt.moving());
  clock.sleep_for(5.0);
  EXPECT_NEAR(pt.true_position_at(clock.now_s()).pan_deg, here, kExact);
}

}  // namespace
}  // namespace patrol::sim
