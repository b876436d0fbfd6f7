// The simulated robot as the daemon owns it: one hardware thread, so acquisitions asked
// for at once run one after the other; variants, routes and injected faults.
#include "daemon/service/sim_hardware.hpp"

#include <gtest/gtest.h>

#include <thread>

namespace patrol::daemon {
namespace {

const std::filesystem::path kScene =
    std::filesystem::path(PATROL_SOURCE_DIR) / "hardware/sim/scenes/paper_lab.json";

/// One sweep and one image per stop: the behaviour under test does not need seven.
SimHardwareParams quick() {
  SimHardwareParams p;
  p.scene = kScene;
  p.acquisition.sweep_pans_deg = {0.0};
  p.acquisition.image_pans_deg = {0.0};
  p.acquisition.tilt_from_deg = -5.0;
  p.acquisition.tilt_to_deg = 5.0;
  return p;
}

/// Building the lab's world takes seconds: the tests share one robot (each leaves it as
/// it found it).
SimHardware& shared() {
  static SimHardware hw(quick());
  return hw;
}

TEST(SimHardware, UnknownVariantAndRouteNameWhatExists) {
  SimHardwareParams p = quick();
  p.variant = "nope";
  try {
    SimHardware hw(p);
    FAIL() << "an unknown variant must be refused";
  } catch (const SimRequestError& e) {
    EXPECT_NE(std::string(e.what()).find("changed"), std::string::npos) << e.what();
  }
  SimHardware& hw = shared();
  EXPECT_EQ(hw.route("reference").size(), hw.scene().route("reference").size());
  try {
    hw.route("lobby");
    FAIL() << "an unknown route must be refused";
  } catch (const SimRequestError& e) {
    EXPECT_NE(std::string(e.what()).find("patrol"), std::string::npos) << e.what();
  }
  EXPECT_THROW(hw.set_variant("nope"), SimRequestError);
  EXPECT_EQ(hw.variant(), "reference");
}

TEST(SimHardware, ConcurrentAcquisitionsNeverInterleave) {
  SimHardware& hw = shared();
  const auto route = hw.route("reference");
  Acquired a, b;
  std::thread other([&] { b = hw.acquire(route[1]); });
  a = hw.acquire(route[0]);
  other.join();
  for (const Acquired* x : {&a, &b}) {
    EXPECT_EQ(x->raw.sweeps.size(), 1U);
    EXPECT_EQ(x->raw.images.size(), 1U);
    EXPECT_GT(x->simulated_s, 0.0);
  }
  // One ran wholly before the other on the hardware thread.
  EXPECT_TRUE(a.ended <= b.started || b.ended <= a.started);
  // Each ended where it was asked to be.
  ASSERT_TRUE(a.raw.T_world_robot_true && b.raw.T_world_robot_true);
  EXPECT_NEAR(a.raw.T_world_robot_true->translation().x(), route[0].x_m, 1e-9);
  EXPECT_NEAR(b.raw.T_world_robot_true->translation().x(), route[1].x_m, 1e-9);
}

TEST(SimHardware, InjectedFaultFailsTheAcquisitionUntilRepaired) {
  SimHardware& hw = shared();
  hw.set_fault("laser", DeviceErrorKind::kTimeout);
  try {
    hw.acquire(std::nullopt);
    FAIL() << "a failing laser must fail the acquisition";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
    EXPECT_EQ(e.device(), "sim laser");
  }
  EXPECT_EQ(hw.describe()["faults"]["laser"], "timeout");
  hw.set_fault("laser", std::nullopt);
  EXPECT_EQ(hw.acquire(std::nullopt).raw.sweeps.size(), 1U);
  EXPECT_THROW(hw.set_fault("wheel", DeviceErrorKind::kFault), SimRequestError);
}

TEST(SimHardware, SwitchingTheVariantKeepsThePose) {
  SimHardware& hw = shared();
  const auto route = hw.route("patrol");
  hw.acquire(route[2]);
  hw.set_variant("changed");
  EXPECT_EQ(hw.variant(), "changed");
  const auto d = hw.describe();
  EXPECT_EQ(d["variant"], "changed");
  EXPECT_NEAR(d["pose"]["x_m"].get<double>(), route[2].x_m, 1e-12);
  const Acquired a = hw.acquire(std::nullopt);
  EXPECT_EQ(a.variant, "changed");
  EXPECT_NEAR(a.raw.T_world_robot_true->translation().x(), route[2].x_m, 1e-9);
  hw.set_variant("reference");
}

}  // namespace
}  // namespace patrol::daemon
