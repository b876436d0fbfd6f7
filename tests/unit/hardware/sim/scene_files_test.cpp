// What every scene file shipped in hardware/sim/scenes/ must hold for the evaluation
// (docs/evaluation.md) to mean anything: patrol poses at other places than the tour's yet
// overlapping it, poses a robot can stand at, and a "relit" variant with the patrol's
// light and no change.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::sim {
namespace {

class SceneFile : public testing::TestWithParam<std::string> {
 protected:
  Scene scene =
      load_scene(std::string(PATROL_SOURCE_DIR "/hardware/sim/scenes/") + GetParam() + ".json");
};

TEST_P(SceneFile, PatrolPosesAreElsewhereButNearTheTour) {
  const auto& ref = scene.route("reference");
  const auto& patrol = scene.route("patrol");
  EXPECT_GE(ref.size(), 10U);
  EXPECT_GE(patrol.size(), 10U);
  for (const auto& p : patrol) {
    double nearest = 1e9;
    for (const auto& r : ref) nearest = std::min(nearest, std::hypot(p.x - r.x, p.y - r.y));
    // Other positions, yet near enough to the tour that the scans overlap (Sec. VI-C).
    EXPECT_GT(nearest, 0.2) << p.x << ", " << p.y;
    EXPECT_LT(nearest, 1.5) << p.x << ", " << p.y;
  }
}

TEST_P(SceneFile, PatrolLightIsDarkerAndWarmerAndRelitChangesNothing) {
  // The changes come with another illumination, so colour normalisation is exercised;
  // "relit" has the same light and no change (false alarms from illumination alone).
  const Lighting& ref = scene.variant("reference").lighting;
  for (const char* name : {"changed", "relit"}) {
    const Lighting& l = scene.variant(name).lighting;
    EXPECT_LT(l.gain * l.tint.mean(), 0.9 * ref.gain * ref.tint.mean()) << name;
    EXPECT_GT(l.tint.x() / l.tint.z(), 1.1 * ref.tint.x() / ref.tint.z()) << name;
  }
  EXPECT_TRUE(ground_truth_changes(scene, "relit").empty());
  EXPECT_FALSE(ground_truth_changes(scene, "changed").empty());
}

TEST_P(SceneFile, EveryPoseIsFreeStandingInsideTheRoom) {
  // The robot (a P3-AT, 0.63 x 0.5 m: 0.4 m half-diagonal) must fit at every pose, and
  // floor and ceiling must be below and above it (inside the room).
  constexpr double kRobotRadius = 0.4;
  const World reference = build_world(scene, "reference", WorldOptions{.shadows = false});
  const World changed = build_world(scene, "changed", WorldOptions{.shadows = false});
  const auto check = [](const World& world, const std::vector<RoutePose>& route) {
    for (std::size_t k = 0; k < route.size(); ++k) {
      const Eigen::Vector3d p(route[k].x, route[k].y, 0.0);
      const auto down = world.cast(p + Eigen::Vector3d(0, 0, 0.5), -Eigen::Vector3d::UnitZ(), 1.0);
      ASSERT_TRUE(down) << "pose " << k;
      EXPECT_NEAR(down->point.z(), 0.0, 1e-9) << "pose " << k;
      EXPECT_EQ(world.object_name(down->object_id), "floor") << "pose " << k;
      const auto up = world.cast(p + Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d::UnitZ(), 5.0);
      ASSERT_TRUE(up) << "pose " << k;
      for (const double z : {0.05, 0.3, 0.6, 0.9, 1.3}) {
        for (int i = 0; i < 72; ++i) {
          const double a = i * std::numbers::pi / 36.0;
          const auto hit = world.cast(p + Eigen::Vector3d(0, 0, z),
                                      Eigen::Vector3d(std::cos(a), std::sin(a), 0.0), kRobotRadius);
          EXPECT_FALSE(hit) << "pose " << k << " at height " << z << " m, bearing " << 5 * i
                            << " deg: " << world.object_name(hit ? hit->object_id : -1);
        }
      }
    }
  };
  check(reference, scene.route("reference"));
  check(changed, scene.route("patrol"));
}

INSTANTIATE_TEST_SUITE_P(Shipped, SceneFile,
                         testing::Values("paper_lab", "office_wing", "store_lab", "reading_room"),
                         [](const testing::TestParamInfo<std::string>& p) { return p.param; });

}  // namespace
}  // namespace patrol::sim
