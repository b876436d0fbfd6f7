// Device removal and return while the daemon runs, on the drivers' side: the LMS 200 and
// the PTU emulators vanish (their pty closes, as a USB-serial adapter unplugged) and come
// back in their power-on state, and the calls the daemon's hardware strand makes (reads,
// and ensure_connected() polls while the device is down) are fed to DeviceHealth the way
// hardware/devices/device_health.hpp describes. Exactly one fault event (the daemon's
// hardware.fault) and one recovery event must come out, the driver must be back in its
// configured state, and its counters must say what happened.

#include <gtest/gtest.h>

#include <chrono>
#include <optional>
#include <thread>
#include <vector>

#include "hardware/devices/device_error.hpp"
#include "hardware/devices/device_health.hpp"
#include "hardware/drivers/lms200_driver.hpp"
#include "hardware/drivers/ptu_driver.hpp"
#include "hardware/emulators/lms200_emulator.hpp"
#include "hardware/emulators/ptu_emulator.hpp"

namespace patrol::drivers {
namespace {

using namespace std::chrono_literals;
using Kind = DeviceHealthEvent::Kind;

/// What the strand publishes, in order.
struct Published {
  std::vector<DeviceHealthEvent> events;
  void note(const std::optional<DeviceHealthEvent>& e) {
    if (e) events.push_back(*e);
  }
};

/// Polls ensure_connected() every 20 ms (the strand's idle loop) for up to `limit`;
/// returns the time it took to come back, or nullopt.
template <typename Driver>
std::optional<double> poll_until_connected(Driver& driver, DeviceHealth& health, Clock& clock,
                                           Published& out, std::chrono::milliseconds limit) {
  const double t0 = clock.now_s();
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (driver.ensure_connected()) {
      out.note(health.succeeded(clock.now_s()));
      return clock.now_s() - t0;
    }
    out.note(
        health.failed(DeviceError(DeviceErrorKind::kDisconnected, health.device(), "not connected"),
                      clock.now_s()));
    std::this_thread::sleep_for(20ms);
  }
  return std::nullopt;
}

TEST(DeviceRemoval, LaserUnpluggedWhileStreamingIsOneFaultThenOneRecovery) {
  emulators::LmsEmulatorOptions eo;
  eo.ranges = [](const emulators::LmsScanRequest& r) { return std::vector<double>(r.count, 2.5); };
  emulators::Lms200Emulator emulator(eo);
  SteadyClock clock;
  Lms200Config config;
  config.device = emulator.device_path();
  config.variant = {100, 100};
  config.reconnect_initial_s = 0.1;
  config.reconnect_max_s = 0.4;
  Lms200Driver laser(config, clock);
  laser.open();
  laser.start();
  DeviceHealth health("LMS 200");
  Published out;
  const auto read = [&]() -> bool {
    try {
      const LaserLine line = laser.read_line(0.3);
      out.note(health.succeeded(clock.now_s()));
      EXPECT_EQ(line.range_mm[line.size() / 2], 2500);
      return true;
    } catch (const DeviceError& e) {
      out.note(health.failed(e, clock.now_s()));
      return false;
    }
  };
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(read());

  emulator.disappear();
  // Lines queued before the loss still come out; then the loss is thrown once.
  for (int i = 0; i < 200 && health.healthy(); ++i) read();
  ASSERT_EQ(out.events.size(), 1U);
  EXPECT_EQ(out.events[0].kind, Kind::kFault);
  EXPECT_EQ(out.events[0].error, DeviceErrorKind::kDisconnected);
  EXPECT_FALSE(laser.connected());
  // Absent for a while: the polls fail (with backoff), no more events.
  EXPECT_FALSE(poll_until_connected(laser, health, clock, out, 300ms).has_value());
  EXPECT_EQ(out.events.size(), 1U);

  emulator.reappear();  // power-on state: 9600 Bd, values on request
  const auto back_after = poll_until_connected(laser, health, clock, out, 5s);
  ASSERT_TRUE(back_after.has_value());
  // At most the longest backoff wait (0.4 s), a probe at the old session rate (0.3 s)
  // and the start-up from 9600 Bd (~0.3 s): 1 s, doubled for a loaded 2-core machine.
  EXPECT_LT(*back_after, 2.0);
  ASSERT_EQ(out.events.size(), 2U);
  EXPECT_EQ(out.events[1].kind, Kind::kRecovered);
  EXPECT_GT(out.events[1].down_for_s, 0.3);
  // Streaming resumed by itself: lines come without another start().
  int lines = 0;
  for (int i = 0; i < 20 && lines < 5; ++i) lines += read() ? 1 : 0;
  EXPECT_EQ(lines, 5);
  EXPECT_EQ(out.events.size(), 2U);
  const Lms200Metrics m = laser.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
  EXPECT_EQ(emulator.mode(), sick::OperatingMode::kContinuousAll);
  EXPECT_EQ(health.counters().faults, 1U);
  EXPECT_EQ(health.counters().recoveries, 1U);
}

TEST(DeviceRemoval, PanTiltUnpluggedWhileIdleIsNoticedByThePoll) {
  emulators::PtuEmulator emulator;
  SteadyClock clock;
  PtuConfig config;
  config.device = emulator.device_path();
  config.reconnect_initial_s = 0.1;
  config.reconnect_max_s = 0.4;
  PtuDriver ptu(config, clock);
  ptu.open();
  ptu.set_speed(60.0, 60.0);
  ptu.move_to_and_wait(10.0, 0.0, 5.0);
  DeviceHealth health("PTU");
  Published out;
  EXPECT_TRUE(poll_until_connected(ptu, health, clock, out, 100ms).has_value());
  EXPECT_TRUE(out.events.empty());

  emulator.disappear();  // nothing is being sent: only the poll can notice
  // The kernel hangs the host's side of the pty up a moment after the device side
  // closes (and bytes read before it come first): a poll or two later it shows.
  bool up = true;
  for (int i = 0; i < 25 && up; ++i) {
    up = ptu.ensure_connected();
    if (up) std::this_thread::sleep_for(20ms);
  }
  ASSERT_FALSE(up);
  out.note(
      health.failed(DeviceError(DeviceErrorKind::kDisconnected, "PTU", "hung up"), clock.now_s()));
  ASSERT_EQ(out.events.size(), 1U);
  EXPECT_EQ(out.events[0].kind, Kind::kFault);
  EXPECT_FALSE(poll_until_connected(ptu, health, clock, out, 300ms).has_value());
  EXPECT_EQ(out.events.size(), 1U);
  // A command while absent fails as a disconnection, without a second event.
  try {
    ptu.position();
    ADD_FAILURE() << "a position from an absent unit";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
    out.note(health.failed(e, clock.now_s()));
  }
  EXPECT_EQ(out.events.size(), 1U);

  emulator.reappear();  // power-on: echo on, verbose, at 0
  const auto back_after = poll_until_connected(ptu, health, clock, out, 5s);
  ASSERT_TRUE(back_after.has_value());
  // The longest backoff wait (0.4 s) and the start-up queries at 9600 Bd (~0.2 s),
  // doubled for a loaded machine.
  EXPECT_LT(*back_after, 1.5);
  ASSERT_EQ(out.events.size(), 2U);
  EXPECT_EQ(out.events[1].kind, Kind::kRecovered);
  EXPECT_TRUE(emulator.terse());
  EXPECT_FALSE(emulator.echo());
  // The unit came back where its power-on put it, and moves again.
  EXPECT_DOUBLE_EQ(ptu.position().pan_deg, 0.0);
  ptu.move_to_and_wait(5.0, 0.0, 5.0);
  EXPECT_NEAR(ptu.position().pan_deg, 5.0, 0.06);  // one step is 0.051 deg
  const PtuMetrics m = ptu.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
}

}  // namespace
}  // namespace patrol::drivers
