// The PowerCube driver against the PowerCube emulator over a pseudo-terminal: start-up,
// every PanTilt call, and each fault the emulator injects. Both are built from the same
// public facts (docs/protocols.md, "Amtec PowerCube"): these tests check consistency
// with them, not a real module.

#include "hardware/drivers/powercube_driver.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "hardware/devices/device_error.hpp"
#include "hardware/emulators/powercube_emulator.hpp"

namespace patrol::drivers {
namespace {

using emulators::FaultSettings;
using emulators::PowerCubeEmulator;
using namespace std::chrono_literals;

constexpr double kDegPerRad = 180.0 / std::numbers::pi;
/// Positions travel as float radians: 1e-7 rad relative is 1e-5 deg at 3 rad.
constexpr double kFloatDeg = 1e-4;

struct Rig {
  explicit Rig(std::uint64_t seed = 1) {
    emulators::PowerCubeEmulatorOptions o;
    o.seed = seed;
    emulator = std::make_unique<PowerCubeEmulator>(o);
    config.device = emulator->device_path();
    config.reconnect_initial_s = 0.1;
    config.reconnect_max_s = 0.4;
  }
  PowerCubeDriver make() { return PowerCubeDriver(config, clock); }
  double pan_deg() const { return emulator->position_rad(11) * kDegPerRad; }
  double tilt_deg() const { return emulator->position_rad(12) * kDegPerRad; }

  SteadyClock clock;
  std::unique_ptr<PowerCubeEmulator> emulator;
  PowerCubeConfig config;
};

TEST(PowerCubeDriver, OpensAndReadsTheSoftLimits) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  const PanTiltLimits l = driver.limits();
  EXPECT_NEAR(l.pan_min_deg, -2.9 * kDegPerRad, kFloatDeg);
  EXPECT_NEAR(l.pan_max_deg, 2.9 * kDegPerRad, kFloatDeg);
  EXPECT_NEAR(l.tilt_min_deg, -0.82 * kDegPerRad, kFloatDeg);
  EXPECT_NEAR(l.tilt_max_deg, 0.54 * kDegPerRad, kFloatDeg);
  EXPECT_DOUBLE_EQ(l.max_pan_speed_deg_s, 60.0);
  EXPECT_EQ(rig.emulator->frames_ignored(), 0U);
}

TEST(PowerCubeDriver, MovesInDegreesAndWaits) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.set_speed(60.0, 60.0);
  driver.move_to_and_wait(10.0, -5.0, 5.0);
  EXPECT_NEAR(rig.pan_deg(), 10.0, kFloatDeg);
  EXPECT_NEAR(rig.tilt_deg(), -5.0, kFloatDeg);
  EXPECT_FALSE(driver.moving());
  const PanTiltSample s = driver.position();
  EXPECT_NEAR(s.pan_deg, 10.0, kFloatDeg);
  EXPECT_NEAR(s.tilt_deg, -5.0, kFloatDeg);
}

TEST(PowerCubeDriver, NegativeSignsTurnTheAxes) {
  Rig rig;
  rig.config.pan_sign = -1;
  rig.config.tilt_sign = -1;
  PowerCubeDriver driver = rig.make();
  driver.open();
  // The tilt range flips with the sign: -0.54..0.82 rad seen as tilt + down.
  EXPECT_NEAR(driver.limits().tilt_max_deg, 0.82 * kDegPerRad, kFloatDeg);
  driver.move_to_and_wait(10.0, 20.0, 5.0);
  EXPECT_NEAR(rig.pan_deg(), -10.0, kFloatDeg);
  EXPECT_NEAR(rig.tilt_deg(), -20.0, kFloatDeg);
  EXPECT_NEAR(driver.position().tilt_deg, 20.0, kFloatDeg);
}

TEST(PowerCubeDriver, PositionsWhileMovingFollowTheSpeed) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.set_speed(20.0, 20.0);
  driver.move_to(0.0, 25.0);
  std::this_thread::sleep_for(100ms);
  const PanTiltSample a = driver.position();
  std::this_thread::sleep_for(300ms);
  const PanTiltSample b = driver.position();
  ASSERT_GT(b.stamp_s, a.stamp_s);
  // 20 deg/s; the stamps are the modules' sampling times within the emulator's 2 ms loop
  // and a loaded machine's scheduling, hence 15 %.
  EXPECT_NEAR((b.tilt_deg - a.tilt_deg) / (b.stamp_s - a.stamp_s), 20.0, 3.0);
  EXPECT_TRUE(driver.moving());
  driver.wait(5.0);
  EXPECT_NEAR(driver.position().tilt_deg, 25.0, kFloatDeg);
}

TEST(PowerCubeDriver, CommandsOutsideTheSoftLimitsAreInvalidArguments) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  EXPECT_THROW(driver.move_to(0.0, 40.0), std::invalid_argument);
  EXPECT_THROW(driver.move_to(170.0, 0.0), std::invalid_argument);
  EXPECT_THROW(driver.set_speed(0.0, 10.0), std::invalid_argument);
  EXPECT_NEAR(rig.tilt_deg(), 0.0, kFloatDeg);  // nothing moved
}

TEST(PowerCubeDriver, HaltStopsWhereTheUnitIs) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.set_speed(10.0, 10.0);
  driver.move_to(40.0, 0.0);
  std::this_thread::sleep_for(300ms);
  driver.halt();
  driver.wait(1.0);
  const double stopped = rig.pan_deg();
  EXPECT_GT(stopped, 1.0);
  EXPECT_LT(stopped, 10.0);
  std::this_thread::sleep_for(100ms);
  EXPECT_DOUBLE_EQ(rig.pan_deg(), stopped);
  EXPECT_NEAR(driver.position().pan_deg, stopped, kFloatDeg);
}

TEST(PowerCubeDriver, SpeedIsClampedToTheConfiguredMaximum) {
  Rig rig;
  rig.config.max_speed_deg_s = 30.0;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.set_speed(90.0, 90.0);
  const auto t0 = std::chrono::steady_clock::now();
  driver.move_to_and_wait(30.0, 0.0, 5.0);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(s, 0.9);  // 30 deg at 30 deg/s, not 90
}

/// Reads `n` positions at rest and returns how many differ from `expected`.
int wrong_reads(PowerCubeDriver& driver, double expected, int n, int* failures) {
  int wrong = 0;
  for (int i = 0; i < n; ++i) {
    try {
      if (std::abs(driver.position().pan_deg - expected) > kFloatDeg) ++wrong;
    } catch (const DeviceError&) {
      ++*failures;
    }
  }
  return wrong;
}

TEST(PowerCubeDriver, CorruptedBytesAreCaughtNeverAWrongPosition) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.move_to_and_wait(12.5, 0.0, 5.0);
  FaultSettings f;
  f.corrupt_byte_probability = 0.02;  // a reply of ~11 bytes is hit one time in five
  rig.emulator->set_faults(f);
  int failures = 0;
  EXPECT_EQ(wrong_reads(driver, 12.5, 40, &failures), 0);
  const PowerCubeMetrics m = driver.metrics();
  EXPECT_GT(m.decoder.bad_checksum + m.decoder.bad_frames + m.timeouts, 0U);
  EXPECT_LE(failures, 2);  // three attempts each: a failed read needs three bad replies
}

TEST(PowerCubeDriver, DroppedBytesCostRetriesOnly) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.move_to_and_wait(-20.0, 0.0, 5.0);
  FaultSettings f;
  f.drop_byte_probability = 0.02;
  rig.emulator->set_faults(f);
  int failures = 0;
  EXPECT_EQ(wrong_reads(driver, -20.0, 40, &failures), 0);
  EXPECT_LE(failures, 2);
  EXPECT_GT(driver.metrics().retries, 0U);
}

TEST(PowerCubeDriver, UnansweredCommandsAreRetriedAndCounted) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  FaultSettings f;
  f.refuse_probability = 0.3;
  rig.emulator->set_faults(f);
  driver.move_to_and_wait(5.0, 5.0, 5.0);
  EXPECT_NEAR(rig.pan_deg(), 5.0, kFloatDeg);
  EXPECT_GT(driver.metrics().retries, 0U);
  EXPECT_GT(rig.emulator->counters().refused_commands, 0U);
}

TEST(PowerCubeDriver, SilenceTimesOutThenCommandsWorkAgain) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  FaultSettings f;
  f.silent = true;
  rig.emulator->set_faults(f);
  try {
    driver.position();
    FAIL() << "a position from a silent unit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
  }
  rig.emulator->set_faults({});
  EXPECT_NEAR(driver.position().pan_deg, 0.0, kFloatDeg);
  EXPECT_GE(driver.metrics().timeouts, 3U);
}

TEST(PowerCubeDriver, DisappearanceIsReportedThenTheUnitIsReopened) {
  Rig rig;
  PowerCubeDriver driver = rig.make();
  driver.open();
  driver.move_to_and_wait(10.0, 0.0, 5.0);
  rig.emulator->disappear();
  try {
    driver.position();
    FAIL() << "a position from a vanished unit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
  }
  EXPECT_FALSE(driver.ensure_connected());  // absent
  rig.emulator->reappear();                 // power-on: at 0
  bool back = false;
  for (int i = 0; i < 100 && !back; ++i) {
    back = driver.ensure_connected();
    if (!back) std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(back);
  EXPECT_NEAR(driver.position().pan_deg, 0.0, kFloatDeg);
  driver.move_to_and_wait(5.0, 0.0, 5.0);
  EXPECT_NEAR(rig.pan_deg(), 5.0, kFloatDeg);
  const PowerCubeMetrics m = driver.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
}

}  // namespace
}  // namespace patrol::drivers
