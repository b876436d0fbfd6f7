// hardware/sim/scenes/paper_lab.json: the lab of the paper's experiment (Sec. VI) must
// hold what the evaluation relies on: the routes of Sec. VI-C, the seven changes of
// Sec. VI-D with their sizes. What every scene file must hold (poses a robot can stand
// at, the patrol lighting) is checked in scene_files_test.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::sim {
namespace {

const Scene& lab() {
  static const Scene scene = load_scene(PATROL_SOURCE_DIR "/hardware/sim/scenes/paper_lab.json");
  return scene;
}

/// The worlds are built once for all tests (textures and light maps take seconds).
const World& world_of(const std::string& variant) {
  static const World reference = build_world(lab(), "reference", WorldOptions{.shadows = false});
  static const World changed = build_world(lab(), "changed", WorldOptions{.shadows = false});
  return variant == "reference" ? reference : changed;
}

/// Box extents sorted ascending, metres.
Eigen::Vector3d sorted_size(const OrientedBox& b) {
  Eigen::Vector3d s = 2.0 * b.half_extents;
  std::sort(s.data(), s.data() + 3);
  return s;
}

const ObjectSpec& object(const std::vector<ObjectSpec>& objects, const std::string& name) {
  const auto it = std::find_if(objects.begin(), objects.end(),
                               [&](const ObjectSpec& o) { return o.name == name; });
  EXPECT_NE(it, objects.end()) << name;
  return *it;
}

TEST(PaperLab, RoutesHaveThePapersPoseCounts) {
  // Sec. VI-C: 22 reference poses, then 24 detection poses (at other positions: checked
  // for every scene file in scene_files_test.cpp).
  EXPECT_EQ(lab().route("reference").size(), 22U);
  EXPECT_EQ(lab().route("patrol").size(), 24U);
}

TEST(PaperLab, ChangedVariantHasTheSevenChangesOfTheExperiment) {
  const auto changes = ground_truth_changes(lab(), "changed");
  std::map<std::string, const GroundTruthChange*> by_id;
  for (const auto& c : changes) by_id[c.id] = &c;
  ASSERT_EQ(changes.size(), 7U);
  for (const char* id : {"A", "B", "C", "D", "E", "a", "b"}) ASSERT_TRUE(by_id.count(id)) << id;
  const auto reference = lab().objects_of("reference");
  // Sizes "approx." in the paper: within 1 cm.
  constexpr double kSizeTol = 0.01;

  // A: the sliding door opened: moved along its own wall, so the doorway is free.
  const GroundTruthChange& a = *by_id["A"];
  EXPECT_EQ(a.kind, ChangeKind::moved);
  EXPECT_EQ(object(reference, a.object).category, "door");
  ASSERT_TRUE(a.before && a.after);
  const Eigen::Vector3d slide = a.after->centre - a.before->centre;
  const Eigen::Vector3d door_width_axis = a.before->rotation.col(0);
  EXPECT_NEAR(std::abs(slide.dot(door_width_axis)), slide.norm(), 1e-9);  // along the wall
  EXPECT_GT(slide.norm(), 2.0 * a.before->half_extents.x() - 0.1);        // doorway open
  EXPECT_TRUE(a.geometric);

  // B, C, D: three chairs moved (range changes).
  for (const char* id : {"B", "C", "D"}) {
    const GroundTruthChange& c = *by_id[id];
    EXPECT_EQ(c.kind, ChangeKind::moved) << id;
    EXPECT_EQ(object(reference, c.object).category, "chair") << id;
    ASSERT_TRUE(c.before && c.after);
    // Moved by more than its own size, so old and new places are separate regions.
    EXPECT_GT((c.after->centre - c.before->centre).head<2>().norm(), 0.5) << id;
    EXPECT_TRUE(c.geometric) << id;
  }

  // E: the 0.15 x 0.25 x 0.4 m box re-positioned.
  const GroundTruthChange& e = *by_id["E"];
  EXPECT_EQ(e.kind, ChangeKind::moved);
  ASSERT_TRUE(e.before && e.after);
  EXPECT_NEAR((sorted_size(*e.before) - Eigen::Vector3d(0.15, 0.25, 0.4)).norm(), 0.0, kSizeTol);
  EXPECT_GT((e.after->centre - e.before->centre).head<2>().norm(), 0.5);
  EXPECT_TRUE(e.geometric);

  // a: two equal 0.4 x 0.4 x 0.5 m boxes of different colours swapped: colour only.
  const GroundTruthChange& s = *by_id["a"];
  EXPECT_EQ(s.kind, ChangeKind::swapped);
  EXPECT_FALSE(s.geometric);
  const ObjectSpec& first = object(reference, s.object);
  const ObjectSpec& second = object(reference, s.other);
  EXPECT_NEAR((sorted_size(first.world_bounds()) - Eigen::Vector3d(0.4, 0.4, 0.5)).norm(), 0.0,
              kSizeTol);
  EXPECT_NEAR((sorted_size(first.world_bounds()) - sorted_size(second.world_bounds())).norm(), 0.0,
              1e-9);
  const Rgb c1 = lab().materials[static_cast<std::size_t>(first.primitives[0].material)].colours[0];
  const Rgb c2 =
      lab().materials[static_cast<std::size_t>(second.primitives[0].material)].colours[0];
  // Clearly different colours: some channel differs by more than half the range.
  EXPECT_GT(std::max({std::abs(c1.r - c2.r), std::abs(c1.g - c2.g), std::abs(c1.b - c2.b)}), 128);
  ASSERT_EQ(s.regions.size(), 2U);
  for (const auto& r : s.regions) EXPECT_EQ(r.role, RegionRole::appearance);

  // b: a coloured paper stripe 0.1 x 0.7 m, a few mm thick, on the floor: colour only.
  const GroundTruthChange& b = *by_id["b"];
  EXPECT_EQ(b.kind, ChangeKind::added);
  ASSERT_TRUE(b.after);
  const Eigen::Vector3d size = sorted_size(*b.after);
  EXPECT_NEAR(size.y(), 0.1, kSizeTol);
  EXPECT_NEAR(size.z(), 0.7, kSizeTol);
  EXPECT_LE(size.x(), 0.005);
  EXPECT_NEAR(b.after->centre.z() - 0.5 * size.x(), 0.0, 1e-6);  // lies on the floor (z = 0)
  EXPECT_FALSE(b.geometric);
}

TEST(PaperLab, HitsCarryTheObjectIdOfTheChangedObjects) {
  // A ray down onto each moved object (chairs, box E) meets it, with the same stable id,
  // at its old place in the reference world and at its new place in the changed one.
  const World& reference = world_of("reference");
  const World& changed = world_of("changed");
  const auto changes = ground_truth_changes(lab(), "changed");
  for (const auto& c : changes) {
    // The door's top is above the door rail: A is checked by the slide test above.
    if (!c.before || !c.after || c.kind != ChangeKind::moved || c.id == "A") continue;
    for (const auto& [world, box] :
         {std::pair{&reference, *c.before}, std::pair{&changed, *c.after}}) {
      // From 1 m above the box's centre straight down: the object's top.
      const Eigen::Vector3d top = box.centre + Eigen::Vector3d(0, 0, box.half_extents.z() + 1.0);
      const auto hit = world->cast(top, -Eigen::Vector3d::UnitZ(), 3.0);
      ASSERT_TRUE(hit) << c.id;
      EXPECT_EQ(hit->object_id, c.object_id)
          << c.id << " hit " << world->object_name(hit->object_id);
    }
  }
}

}  // namespace
}  // namespace patrol::sim
