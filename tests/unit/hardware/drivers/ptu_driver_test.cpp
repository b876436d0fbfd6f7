// The FLIR / DP pan-tilt driver against the PTU emulator over a pseudo-terminal: start-up,
// every command, and each fault the emulator injects.

#include "hardware/drivers/ptu_driver.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "hardware/devices/device_error.hpp"
#include "hardware/emulators/ptu_emulator.hpp"

namespace patrol::drivers {
namespace {

using emulators::FaultSettings;
using emulators::PtuEmulator;
using emulators::PtuEmulatorOptions;
using ptu::Axis;
using namespace std::chrono_literals;

// Emulator defaults: pan 185.1428"/step over +-3090 steps (+-158.9 deg), tilt
// 46.2857"/step over -3270..2180 (-42.04..28.03 deg).
constexpr double kPanDegPerStep = 185.1428 / 3600.0;
constexpr double kTiltDegPerStep = 46.2857 / 3600.0;

struct Rig {
  explicit Rig(std::uint64_t seed = 1) {
    PtuEmulatorOptions o;
    o.seed = seed;
    emulator = std::make_unique<PtuEmulator>(o);
    config.device = emulator->device_path();
    config.reconnect_initial_s = 0.1;
    config.reconnect_max_s = 0.4;
  }
  PtuDriver make() { return PtuDriver(config, clock); }
  double pan_deg() const { return emulator->position_steps(Axis::kPan) * kPanDegPerStep; }
  double tilt_deg() const { return emulator->position_steps(Axis::kTilt) * kTiltDegPerStep; }

  SteadyClock clock;
  std::unique_ptr<PtuEmulator> emulator;
  PtuConfig config;
};

TEST(PtuDriver, StartsUpTerseWithoutEchoAndReadsTheCalibration) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  EXPECT_TRUE(rig.emulator->terse());
  EXPECT_FALSE(rig.emulator->echo());
  EXPECT_DOUBLE_EQ(driver.calibration(Axis::kPan).arcsec_per_step, 185.1428);
  EXPECT_EQ(driver.calibration(Axis::kTilt).min_steps, -3270);
  EXPECT_EQ(driver.calibration(Axis::kTilt).max_steps, 2180);
  const PanTiltLimits l = driver.limits();
  EXPECT_NEAR(l.pan_max_deg, 3090 * kPanDegPerStep, 1e-9);
  EXPECT_NEAR(l.pan_min_deg, -3090 * kPanDegPerStep, 1e-9);
  EXPECT_NEAR(l.tilt_min_deg, -3270 * kTiltDegPerStep, 1e-9);
  EXPECT_NEAR(l.tilt_max_deg, 2180 * kTiltDegPerStep, 1e-9);
  const PtuMetrics m = driver.metrics();
  EXPECT_EQ(m.retries, 0U);
  EXPECT_EQ(m.garbled, 0U);
  EXPECT_GT(m.parser.echo_bytes, 0U);  // the power-on echo of the first commands
}

TEST(PtuDriver, MovesInDegreesAndWaits) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 40.0);
  driver.move_to(30.0, -10.0);
  EXPECT_TRUE(driver.moving());
  driver.wait(5.0);
  EXPECT_FALSE(driver.moving());
  // The nearest step: within half a step of the command.
  EXPECT_NEAR(rig.pan_deg(), 30.0, 0.5 * kPanDegPerStep);
  EXPECT_NEAR(rig.tilt_deg(), -10.0, 0.5 * kTiltDegPerStep);
  const PanTiltSample s = driver.position();
  EXPECT_DOUBLE_EQ(s.pan_deg, rig.pan_deg());
  EXPECT_DOUBLE_EQ(s.tilt_deg, rig.tilt_deg());
}

TEST(PtuDriver, NegativeSignsTurnTheAxes) {
  Rig rig;
  rig.config.tilt_sign = -1;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(10.0, 20.0, 5.0);
  EXPECT_NEAR(rig.tilt_deg(), -20.0, 0.5 * kTiltDegPerStep);  // the unit's -20 is our +20
  EXPECT_NEAR(driver.position().tilt_deg, 20.0, 0.5 * kTiltDegPerStep);
  const PanTiltLimits l = driver.limits();
  EXPECT_NEAR(l.tilt_min_deg, -2180 * kTiltDegPerStep, 1e-9);
}

TEST(PtuDriver, PositionIsStampedWithinTheQueryWhileMoving) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(20.0, 20.0);
  driver.move_to(60.0, 0.0);
  std::this_thread::sleep_for(100ms);
  for (int i = 0; i < 5; ++i) {
    const double t0 = rig.clock.now_s();
    const double before = rig.pan_deg();
    const PanTiltSample s = driver.position();
    const double after = rig.pan_deg();
    const double t1 = rig.clock.now_s();
    EXPECT_GE(s.stamp_s, t0);
    EXPECT_LE(s.stamp_s, t1);
    // The reading is the position at some moment of the query, rounded to a step.
    EXPECT_GE(s.pan_deg, before - 0.5 * kPanDegPerStep - 1e-9);
    EXPECT_LE(s.pan_deg, after + 0.5 * kPanDegPerStep + 1e-9);
  }
  driver.halt();
}

TEST(PtuDriver, HaltStopsWhereTheUnitIs) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(20.0, 20.0);
  driver.move_to(60.0, 0.0);
  std::this_thread::sleep_for(200ms);
  driver.halt();
  EXPECT_FALSE(driver.moving());
  const double at = rig.pan_deg();
  EXPECT_GT(at, 1.0);
  EXPECT_LT(at, 59.0);
  std::this_thread::sleep_for(100ms);
  EXPECT_DOUBLE_EQ(rig.pan_deg(), at);
  driver.wait(1.0);  // nothing left to wait for
}

TEST(PtuDriver, CommandsOutsideTheLimitsAreInvalidArguments) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  const std::uint64_t sent = rig.emulator->commands();
  EXPECT_THROW(driver.move_to(170.0, 0.0), std::invalid_argument);
  EXPECT_THROW(driver.move_to(0.0, -50.0), std::invalid_argument);
  EXPECT_THROW(driver.move_to(std::nan(""), 0.0), std::invalid_argument);
  EXPECT_THROW(driver.set_speed(0.0, 10.0), std::invalid_argument);
  EXPECT_THROW(driver.set_acceleration(-1.0, 10.0), std::invalid_argument);
  std::this_thread::sleep_for(50ms);
  EXPECT_EQ(rig.emulator->commands(), sent);  // none of them reached the unit
}

TEST(PtuDriver, SpeedIsClampedToTheConfiguredMaximum) {
  Rig rig;
  rig.config.max_speed_deg_s = 30.0;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(100.0, 100.0);
  driver.move_to(15.0, 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  driver.wait(5.0);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // 15 deg at 30 deg/s = 0.5 s (at 100 deg/s it would be 0.15 s); the command round
  // trips at 9600 Bd take tens of ms, so 0.35 s is a safe lower bound.
  EXPECT_GT(s, 0.35);
}

TEST(PtuDriver, AccelerationAndReset) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_acceleration(100.0, 100.0);
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(20.0, 10.0, 5.0);
  driver.reset();  // the emulator's R returns both axes to 0 in 0.3 s
  EXPECT_DOUBLE_EQ(rig.pan_deg(), 0.0);
  EXPECT_DOUBLE_EQ(driver.position().pan_deg, 0.0);
  EXPECT_FALSE(driver.moving());
}

TEST(PtuDriver, WaitTimesOutThenTheLateReplyIsAbsorbed) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(40.0, 40.0);
  driver.move_to(20.0, 0.0);  // 0.5 s
  EXPECT_THROW(driver.wait(0.1), DeviceError);
  driver.wait(5.0);  // the "*" of the first A comes late; the driver stays in step
  EXPECT_NEAR(driver.position().pan_deg, 20.0, 0.5 * kPanDegPerStep);
  EXPECT_GE(driver.metrics().resyncs, 1U);
}

TEST(PtuDriver, LimitSwitchHitIsAFaultOfTheMove) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(20.0, 20.0);
  driver.move_to(60.0, 0.0);
  std::this_thread::sleep_for(150ms);
  rig.emulator->inject_limit_hit(Axis::kPan);
  try {
    driver.wait(5.0);
    FAIL() << "wait succeeded although the pan axis hit its limit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kFault);
    EXPECT_NE(std::string(e.what()).find("pan axis hit its limit"), std::string::npos);
  }
  EXPECT_EQ(driver.metrics().limit_hits, 1U);
  EXPECT_FALSE(driver.moving());
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(0.0, 0.0, 5.0);  // a new move works
  EXPECT_NEAR(rig.pan_deg(), 0.0, 1e-9);
}

// ---- Faults ------------------------------------------------------------------------------

TEST(PtuDriver, RefusalsAreRetriedAndCounted) {
  Rig rig(3);
  rig.config.attempts = 8;  // 0.3^8: refused 8 times running is 1 in 15000
  rig.emulator->set_faults({.refuse_probability = 0.3});
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(10.0, 5.0, 5.0);
  EXPECT_NEAR(driver.position().pan_deg, 10.0, 0.5 * kPanDegPerStep);
  const PtuMetrics m = driver.metrics();
  EXPECT_GT(m.refusals, 0U);
  EXPECT_EQ(m.refusals, rig.emulator->counters().refused_commands);
}

// Positions read at rest through a faulty line. The protocol has no checksum, but a
// unit at rest must read exactly its target, so every reading returned is exact.
void expect_exact_positions(const FaultSettings& faults, std::uint64_t seed) {
  Rig rig(seed);
  rig.config.attempts = 8;
  rig.config.command_timeout_s = 0.3;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(12.0, -7.0, 5.0);
  rig.emulator->set_faults(faults);
  int ok = 0;
  for (int i = 0; i < 40; ++i) {
    try {
      const PanTiltSample s = driver.position();
      EXPECT_DOUBLE_EQ(s.pan_deg, rig.pan_deg());
      EXPECT_DOUBLE_EQ(s.tilt_deg, rig.tilt_deg());
      ++ok;
    } catch (const DeviceError& e) {
      EXPECT_NE(e.kind(), DeviceErrorKind::kDisconnected);
    }
  }
  rig.emulator->set_faults({});
  EXPECT_GE(ok, 30);  // most reads get through
  const PtuMetrics m = driver.metrics();
  EXPECT_GT(m.garbled + m.implausible_positions + m.timeouts, 0U);  // the faults did hit
}

TEST(PtuDriver, CorruptedBytesNeverGiveAWrongPositionAtRest) {
  expect_exact_positions({.corrupt_byte_probability = 0.02}, 5);
}

TEST(PtuDriver, DroppedBytesNeverGiveAWrongPositionAtRest) {
  expect_exact_positions({.drop_byte_probability = 0.02}, 6);
}

// Moving, a changed digit is caught unless its error is within the motion's bounds: the
// reading lies between the last one and the target, no farther than the speed allows.
TEST(PtuDriver, CorruptedBytesWhileMovingStayWithinTheMotionsBounds) {
  Rig rig(11);
  rig.config.attempts = 8;
  rig.config.command_timeout_s = 0.3;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(20.0, 20.0);
  driver.move_to(40.0, 20.0);  // 2 s
  rig.emulator->set_faults({.corrupt_byte_probability = 0.02, .drop_byte_probability = 0.02});
  int ok = 0;
  for (int i = 0; i < 25; ++i) {
    const double before = rig.pan_deg();
    try {
      const PanTiltSample s = driver.position();
      const double after = rig.pan_deg();
      // Within the reading's query, plus the margin and the retries' time at 20 deg/s.
      EXPECT_GE(s.pan_deg, before - 0.1 - 0.5 * kPanDegPerStep);
      EXPECT_LE(s.pan_deg, after + 0.1 + 0.5 * kPanDegPerStep);
      ++ok;
    } catch (const DeviceError& e) {
      EXPECT_NE(e.kind(), DeviceErrorKind::kDisconnected);
    }
  }
  rig.emulator->set_faults({});
  EXPECT_GE(ok, 15);
  driver.halt();
}

TEST(PtuDriver, SilenceTimesOutThenCommandsWorkAgain) {
  Rig rig;
  rig.config.command_timeout_s = 0.2;
  PtuDriver driver = rig.make();
  driver.open();
  rig.emulator->set_faults({.silent = true});
  try {
    driver.position();
    FAIL() << "a position from a silent unit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
  }
  rig.emulator->set_faults({});
  EXPECT_DOUBLE_EQ(driver.position().pan_deg, 0.0);
  EXPECT_GE(driver.metrics().timeouts, 3U);
}

TEST(PtuDriver, DisappearanceIsReportedThenTheUnitIsReopened) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(10.0, 0.0, 5.0);
  rig.emulator->disappear();
  try {
    driver.position();
    FAIL() << "a position from a vanished unit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
  }
  EXPECT_THROW(driver.position(), DeviceError);  // absent: reopening fails
  rig.emulator->reappear();                      // power-on state: echo, verbose, at 0
  std::this_thread::sleep_for(450ms);            // past the longest backoff
  const PanTiltSample s = driver.position();
  EXPECT_DOUBLE_EQ(s.pan_deg, 0.0);
  EXPECT_TRUE(rig.emulator->terse());
  EXPECT_FALSE(rig.emulator->echo());
  driver.move_to_and_wait(5.0, 0.0, 5.0);
  EXPECT_NEAR(rig.pan_deg(), 5.0, 0.5 * kPanDegPerStep);
  const PtuMetrics m = driver.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
}

TEST(PtuDriver, RebootBehindTheDriversBackIsResynchronised) {
  Rig rig;
  PtuDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(10.0, 0.0, 5.0);
  rig.emulator->power_cycle();  // echo and verbose again, positions 0
  // The first read after the reboot gets a verbose, echoed answer: garbled, resync
  // (which repeats FT ED CI), retried; the jump to 0 is believed once two reads agree.
  const PanTiltSample s = driver.position();
  EXPECT_DOUBLE_EQ(s.pan_deg, 0.0);
  EXPECT_TRUE(rig.emulator->terse());
  EXPECT_GE(driver.metrics().resyncs, 1U);
}

}  // namespace
}  // namespace patrol::drivers
