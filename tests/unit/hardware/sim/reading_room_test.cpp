// hardware/sim/scenes/reading_room.json: the fourth evaluation scene (issue 5), written
// after the detector's defaults and the vanished-colour values were chosen on the other
// three, as a held-out check: a removed copier, a book cart added in the middle of the
// room, a moved armchair and two same-size poster replacements (one cream on cream).
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol::sim {
namespace {

const Scene& room() {
  static const Scene scene = load_scene(PATROL_SOURCE_DIR "/hardware/sim/scenes/reading_room.json");
  return scene;
}

TEST(ReadingRoom, ChangedVariantHasTheFiveHeldOutChanges) {
  const auto changes = ground_truth_changes(room(), "changed");
  std::map<std::string, const GroundTruthChange*> by_id;
  for (const auto& c : changes) by_id[c.id] = &c;
  ASSERT_EQ(changes.size(), 5U);
  for (const char* id : {"R", "M", "V", "P", "Q"}) ASSERT_TRUE(by_id.count(id)) << id;

  const GroundTruthChange& removed = *by_id["R"];
  EXPECT_EQ(removed.kind, ChangeKind::removed);
  EXPECT_TRUE(removed.geometric);
  ASSERT_EQ(removed.regions.size(), 1U);
  EXPECT_EQ(removed.regions[0].role, RegionRole::old_place);

  // M: its box keeps over 2 m from every wall of the 11 x 6 m room.
  const GroundTruthChange& added = *by_id["M"];
  EXPECT_EQ(added.kind, ChangeKind::added);
  ASSERT_TRUE(added.after);
  const Eigen::Vector3d c = added.after->centre;
  const Eigen::Vector3d e = added.after->half_extents;
  EXPECT_GT(std::min({c.x() - e.x(), 11.0 - c.x() - e.x(), c.y() - e.y(), 6.0 - c.y() - e.y()}),
            2.0);

  // V: moved by more than its size, so old and new places are separate regions.
  const GroundTruthChange& moved = *by_id["V"];
  EXPECT_EQ(moved.kind, ChangeKind::moved);
  ASSERT_TRUE(moved.before && moved.after);
  EXPECT_GT((moved.after->centre - moved.before->centre).head<2>().norm(), 1.5);

  // P and Q: same-size replacements, appearance only.
  for (const char* id : {"P", "Q"}) {
    const GroundTruthChange& poster = *by_id[id];
    EXPECT_EQ(poster.kind, ChangeKind::retextured) << id;
    EXPECT_FALSE(poster.geometric) << id;
    ASSERT_TRUE(poster.before && poster.after) << id;
    EXPECT_NEAR((poster.after->half_extents - poster.before->half_extents).norm(), 0.0, 1e-9);
    EXPECT_NEAR((poster.after->centre - poster.before->centre).norm(), 0.0, 1e-9);
  }
}

}  // namespace
}  // namespace patrol::sim
