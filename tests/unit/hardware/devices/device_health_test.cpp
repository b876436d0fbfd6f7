// DeviceHealth: the fault / recovery transitions the daemon publishes as hardware.fault
// (and its all-clear), from the successes and DeviceErrors of the calls on one device.

#include "hardware/devices/device_health.hpp"

#include <gtest/gtest.h>

namespace patrol {
namespace {

using Kind = DeviceHealthEvent::Kind;

DeviceError error(DeviceErrorKind kind) { return {kind, "LMS 200", "test"}; }

TEST(DeviceHealth, DisconnectionIsAFaultOnceThenRecoveryOnce) {
  DeviceHealth h("LMS 200");
  EXPECT_FALSE(h.succeeded(1.0).has_value());  // healthy stays quiet
  const auto fault = h.failed(error(DeviceErrorKind::kDisconnected), 2.0);
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->kind, Kind::kFault);
  EXPECT_EQ(fault->device, "LMS 200");
  EXPECT_EQ(fault->error, DeviceErrorKind::kDisconnected);
  EXPECT_EQ(fault->message, "LMS 200: disconnected: test");
  EXPECT_DOUBLE_EQ(fault->stamp_s, 2.0);
  EXPECT_FALSE(h.healthy());
  // While it stays down (the driver's reopening attempts fail), no further events.
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kDisconnected), 2.5).has_value());
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kTimeout), 3.0).has_value());
  const auto back = h.succeeded(5.25);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->kind, Kind::kRecovered);
  EXPECT_DOUBLE_EQ(back->down_for_s, 3.25);
  EXPECT_EQ(back->message, "back after 3.2 s");
  EXPECT_TRUE(h.healthy());
  EXPECT_FALSE(h.succeeded(6.0).has_value());
  EXPECT_EQ(h.counters().failures, 3U);
  EXPECT_EQ(h.counters().faults, 1U);
  EXPECT_EQ(h.counters().recoveries, 1U);
}

TEST(DeviceHealth, DeviceFaultIsImmediate) {
  DeviceHealth h("PTU");
  const auto fault = h.failed(error(DeviceErrorKind::kFault), 1.0);
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->error, DeviceErrorKind::kFault);
}

TEST(DeviceHealth, TransientErrorsOnlyInARow) {
  DeviceHealthParams p;
  p.transient_failures_for_fault = 3;
  DeviceHealth h("LMS 200", p);
  // Two timeouts, a success, two protocol errors: each run is shorter than three.
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kTimeout), 1.0).has_value());
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kTimeout), 2.0).has_value());
  EXPECT_FALSE(h.succeeded(3.0).has_value());
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kProtocol), 4.0).has_value());
  EXPECT_FALSE(h.failed(error(DeviceErrorKind::kTimeout), 5.0).has_value());
  EXPECT_TRUE(h.healthy());
  // The third in a row is a fault (a silent device), stamped when it was decided.
  const auto fault = h.failed(error(DeviceErrorKind::kTimeout), 6.0);
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->error, DeviceErrorKind::kTimeout);
  EXPECT_DOUBLE_EQ(h.down_since_s(), 6.0);
}

}  // namespace
}  // namespace patrol
