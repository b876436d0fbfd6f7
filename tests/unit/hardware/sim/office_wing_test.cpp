// hardware/sim/scenes/office_wing.json: the second evaluation scene (issue 5), with other
// furniture than the paper's lab and the kinds of change the paper's experiment lacks: a
// removed object, an object added in the middle of the room, a poster replaced by another
// of the same size, a hinged door opened and a chair moved.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::sim {
namespace {

const Scene& wing() {
  static const Scene scene = load_scene(PATROL_SOURCE_DIR "/hardware/sim/scenes/office_wing.json");
  return scene;
}

TEST(OfficeWing, ChangedVariantHasFiveChangesOfFiveKinds) {
  const auto changes = ground_truth_changes(wing(), "changed");
  std::map<std::string, const GroundTruthChange*> by_id;
  for (const auto& c : changes) by_id[c.id] = &c;
  ASSERT_EQ(changes.size(), 5U);
  for (const char* id : {"A", "B", "c", "D", "E"}) ASSERT_TRUE(by_id.count(id)) << id;

  // A: removed: only an old place, geometric.
  const GroundTruthChange& removed = *by_id["A"];
  EXPECT_EQ(removed.kind, ChangeKind::removed);
  EXPECT_TRUE(removed.before && !removed.after);
  EXPECT_TRUE(removed.geometric);
  ASSERT_EQ(removed.regions.size(), 1U);
  EXPECT_EQ(removed.regions[0].role, RegionRole::old_place);

  // B: added in the middle of the room: its box keeps well clear (> 1.5 m) of every wall
  // of the 9 x 7.5 m room, so no wall Gaussian can explain it.
  const GroundTruthChange& added = *by_id["B"];
  EXPECT_EQ(added.kind, ChangeKind::added);
  ASSERT_TRUE(added.after);
  const Eigen::Vector3d c = added.after->centre;
  EXPECT_GT(std::min({c.x(), 9.0 - c.x(), c.y(), 7.5 - c.y()}), 1.5 + 0.5);
  EXPECT_TRUE(added.geometric);
  ASSERT_EQ(added.regions.size(), 1U);
  EXPECT_EQ(added.regions[0].role, RegionRole::new_place);

  // c: a poster replaced by another of the same size: appearance only, not geometric.
  const GroundTruthChange& poster = *by_id["c"];
  EXPECT_EQ(poster.kind, ChangeKind::retextured);
  EXPECT_FALSE(poster.geometric);
  ASSERT_TRUE(poster.before && poster.after);
  EXPECT_NEAR((poster.after->half_extents - poster.before->half_extents).norm(), 0.0, 1e-9);
  EXPECT_NEAR((poster.after->centre - poster.before->centre).norm(), 0.0, 1e-9);

  // D: the door swung open about its hinge (the object's origin): the leaf's centre moves
  // by about its width / sqrt(2) * 2 sin(40 deg), and the hinge stays.
  const GroundTruthChange& door = *by_id["D"];
  EXPECT_EQ(door.kind, ChangeKind::moved);
  ASSERT_TRUE(door.before && door.after);
  EXPECT_GT((door.after->centre - door.before->centre).head<2>().norm(), 0.5);
  EXPECT_TRUE(door.geometric);

  // E: a chair moved by more than its size, so old and new places are separate regions.
  const GroundTruthChange& chair = *by_id["E"];
  EXPECT_EQ(chair.kind, ChangeKind::moved);
  ASSERT_TRUE(chair.before && chair.after);
  EXPECT_GT((chair.after->centre - chair.before->centre).head<2>().norm(), 0.5);
}

TEST(OfficeWing, TheOpenedDoorFreesTheDoorway) {
  // A ray through the doorway's middle, from inside the room, meets the closed leaf in the
  // reference world and the corridor's far wall once the door is open.
  const World reference = build_world(wing(), "reference", WorldOptions{.shadows = false});
  const World changed = build_world(wing(), "changed", WorldOptions{.shadows = false});
  const Eigen::Vector3d from(8.5, 6.3, 1.0);
  const Eigen::Vector3d east = Eigen::Vector3d::UnitX();
  const auto closed = reference.cast(from, east, 5.0);
  const auto open = changed.cast(from, east, 5.0);
  ASSERT_TRUE(closed && open);
  EXPECT_EQ(reference.object_name(closed->object_id), "door");
  EXPECT_EQ(changed.object_name(open->object_id), "corridor");
  EXPECT_GT(open->point.x() - closed->point.x(), 1.0);  // the corridor is 1.5 m deep
}

}  // namespace
}  // namespace patrol::sim
