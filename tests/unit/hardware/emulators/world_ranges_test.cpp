// The LMS 200 emulator backed by the simulated world, read through the real driver: the
// same lines as the simulated laser (hardware/sim) gives, beam for beam, and the
// pan-tilt angles steer the beams.

#include "hardware/emulators/world_ranges.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>

#include "hardware/drivers/lms200_driver.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol::emulators {
namespace {

/// A room: walls 3 m ahead (x), 2 m to each side (y), 4 m behind, a floor (no ceiling);
/// a window in the left wall and a box on the floor ahead.
std::shared_ptr<const sim::World> room() {
  const auto doc = nlohmann::json::parse(R"({
    "format": "patrol-scene", "version": 1, "name": "room",
    "materials": {"grey": {"type": "solid", "colour": [128, 128, 128]}},
    "objects": [
      {"name": "front", "material": "grey",
       "primitives": [{"type": "quad", "centre": [3, 0, 1.5], "size": [10, 10], "normal": [-1, 0, 0]}]},
      {"name": "back", "material": "grey",
       "primitives": [{"type": "quad", "centre": [-4, 0, 1.5], "size": [10, 10], "normal": [1, 0, 0]}]},
      {"name": "left", "material": "grey",
       "primitives": [{"type": "quad", "centre": [-0.5, 2, 1.5], "size": [10, 10], "normal": [0, -1, 0]}]},
      {"name": "right", "material": "grey",
       "primitives": [{"type": "quad", "centre": [-0.5, -2, 1.5], "size": [10, 10], "normal": [0, 1, 0]}]},
      {"name": "floor", "material": "grey",
       "primitives": [{"type": "quad", "centre": [-0.5, 0, 0], "size": [10, 10], "normal": [0, 0, 1]}]},
      {"name": "window", "material": "grey", "window": true,
       "primitives": [{"type": "quad", "centre": [1, 1.99, 1], "size": [0.6, 0.6], "normal": [0, -1, 0]}]},
      {"name": "box", "material": "grey",
       "primitives": [{"type": "box", "centre": [1.5, -0.5, 0.25], "size": [0.4, 0.4, 0.5]}]}
    ],
    "lighting": {"ambient": 1.0, "lights": []},
    "routes": {"reference": [[0, 0, 0]], "patrol": [[0, 0, 0]]}
  })");
  return std::make_shared<const sim::World>(
      sim::build_world(sim::parse_scene(doc, "room"), "reference"));
}

struct Bench {
  Bench(const Transform& T_world_robot, PanTiltAngles angles, sick::Variant variant = {100, 25})
      : world(room()), view(world, options()) {
    view.set_robot_pose(T_world_robot);
    view.set_pantilt(angles);
    LmsEmulatorOptions o;
    o.ranges = view.source();
    emulator = std::make_unique<Lms200Emulator>(o);
    drivers::Lms200Config c;
    c.device = emulator->device_path();
    c.variant = variant;
    driver = std::make_unique<drivers::Lms200Driver>(c, clock);
    driver->open();
  }
  static WorldLaserOptions options() {
    WorldLaserOptions o;
    o.range_sigma_m = 0.0;  // exact ranges: compared with the noise-free simulated laser
    return o;
  }
  std::shared_ptr<const sim::World> world;
  WorldLaserView view;
  SteadyClock clock;
  std::unique_ptr<Lms200Emulator> emulator;
  std::unique_ptr<drivers::Lms200Driver> driver;
};

/// The simulated laser's line at the same pose and angles (noise off).
LaserLine simulated_line(const sim::World& world, const Transform& T_world_robot, double pan,
                         double tilt) {
  sim::SimRigParams p;
  p.laser.range_sigma_m = 0.0;
  sim::SimRig rig(world, p);
  rig.teleport(T_world_robot);
  rig.pantilt().set_speed(1000.0, 1000.0);
  rig.pantilt().move_to_and_wait(pan, tilt, 10.0);
  return rig.laser().measure(rig.clock().now_s(), 0);
}

void expect_same_as_simulated(Bench& bench, const Transform& T, double pan, double tilt) {
  const LaserLine line = bench.driver->single_scan();
  const LaserLine sim = simulated_line(*bench.world, T, pan, tilt);
  ASSERT_EQ(line.size(), sim.size());
  EXPECT_DOUBLE_EQ(line.first_angle_deg, sim.first_angle_deg);
  EXPECT_DOUBLE_EQ(line.step_deg, sim.step_deg);
  std::size_t returns = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    // Both round to the millimetre; the emulator's metres go through one more
    // conversion, so 1 mm is the tolerance.
    ASSERT_EQ(line.no_return[i] == NoReturn::kNone, sim.no_return[i] == NoReturn::kNone)
        << "beam " << i;
    if (line.no_return[i] != NoReturn::kNone) continue;
    EXPECT_NEAR(line.range_mm[i], sim.range_mm[i], 1.0) << "beam " << i;
    ++returns;
  }
  EXPECT_GT(returns, line.size() / 2);
}

TEST(WorldRanges, StraightAheadIsTheFrontWall) {
  Bench bench(Transform::Identity(), {0.0, 0.0});
  const LaserLine line = bench.driver->single_scan();
  ASSERT_EQ(line.size(), 401U);
  // Beam 200 is straight ahead (laser angle 0) at 1 m height: the wall 3 m away.
  EXPECT_EQ(line.range_mm[200], 3000);
  // Beam 0 (50 deg right) meets the right wall (y = -2) at 2 / sin 50.
  const double expect = 2.0 / std::sin(50.0 * std::numbers::pi / 180.0) * 1000.0;
  EXPECT_NEAR(line.range_mm[0], expect, 1.0);
}

TEST(WorldRanges, TheSameLinesAsTheSimulatedLaser) {
  const Transform T = planar_pose(0.3, -0.2, 0.4);
  Bench bench(T, {0.0, 0.0});
  expect_same_as_simulated(bench, T, 0.0, 0.0);
}

TEST(WorldRanges, PanAndTiltSteerTheBeams) {
  const Transform T = planar_pose(0.0, 0.0, 0.0);
  Bench bench(T, {40.0, 25.0});  // left and down: the box, the floor, the left wall
  expect_same_as_simulated(bench, T, 40.0, 25.0);
}

TEST(WorldRanges, AWindowGivesNoReturn) {
  // Pan 90: the laser looks at the left wall; its centre beam at 1 m height hits the
  // window (0.7..1.3 m high, x 0.7..1.3) when the robot stands at x = 1.
  Bench bench(planar_pose(1.0, 0.0, 0.0), {90.0, 0.0});
  const LaserLine line = bench.driver->single_scan();
  EXPECT_EQ(line.no_return[200], NoReturn::kMaxRange);
  EXPECT_NE(line.no_return[0], NoReturn::kMaxRange);  // 50 deg to the side: the wall
}

}  // namespace
}  // namespace patrol::emulators
