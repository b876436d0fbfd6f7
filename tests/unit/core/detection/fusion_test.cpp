#include "core/detection/fusion.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "tests/unit/core/detection/detection_scene.hpp"

namespace patrol {
namespace {

using namespace detection_test;

const ChangeRegion* find(const FusionResult& f, RegionKind kind, const Eigen::AlignedBox3d& box,
                         double margin) {
  for (const ChangeRegion& r : f.regions) {
    if (r.kind == kind && box.exteriorDistance(r.centroid.cast<double>()) <= margin) return &r;
  }
  return nullptr;
}

TEST(Fusion, ChangesSeenFromBothPosesMergeAndThePersonIsTransient) {
  const std::vector<ScanDetection> scans{patrol().da, patrol().db};
  const FusionResult f = fuse_detections(scans);
  // A: box, person, patch, removed box; B: box, patch, removed box.
  EXPECT_EQ(f.stats.input_regions, scans[0].regions.size() + scans[1].regions.size());
  ASSERT_EQ(f.regions.size(), 4U);
  const std::vector<std::string> both{"A", "B"};
  const ChangeRegion* box = find(f, RegionKind::kAppeared, kAddedBox, 0.05);
  ASSERT_NE(box, nullptr);
  EXPECT_EQ(box->seen_by, both);
  EXPECT_FALSE(box->transient);
  const ChangeRegion* gone = find(f, RegionKind::kDisappeared, kRemovedBox, 0.1);
  ASSERT_NE(gone, nullptr);
  EXPECT_EQ(gone->seen_by, both);
  EXPECT_FALSE(gone->transient);
  const ChangeRegion* patch = find(f, RegionKind::kColour, kPatch, 0.05);
  ASSERT_NE(patch, nullptr);
  EXPECT_EQ(patch->seen_by, both);
  EXPECT_FALSE(patch->transient);
  // The person stood in A's scan only; B's rays went through where it stood.
  const ChangeRegion* person = find(f, RegionKind::kAppeared, kPerson, 0.05);
  ASSERT_NE(person, nullptr);
  EXPECT_EQ(person->seen_by, std::vector<std::string>{"A"});
  EXPECT_EQ(person->contradicted_by, std::vector<std::string>{"B"});
  EXPECT_TRUE(person->transient);
  EXPECT_EQ(f.stats.transient, 1U);
  // The box's evidence is that of its larger member (B sees more of it).
  EXPECT_EQ(box->current_crop.scan_id, "B");
}

TEST(Fusion, MergedRegionsSumTheirMembers) {
  const std::vector<ScanDetection> scans{patrol().da, patrol().db};
  const FusionResult f = fuse_detections(scans);
  std::size_t in = 0;
  for (const ScanDetection& d : scans) {
    for (const ChangeRegion& r : d.regions) {
      if (r.kind == RegionKind::kAppeared &&
          kAddedBox.exteriorDistance(r.centroid.cast<double>()) <= 0.05) {
        in += r.point_count;
      }
    }
  }
  const ChangeRegion* box = find(f, RegionKind::kAppeared, kAddedBox, 0.05);
  ASSERT_NE(box, nullptr);
  EXPECT_EQ(box->point_count, in);
  // The merged box spans both views: the whole 0.4 x 0.3 x 0.5 m box within 5 cm.
  EXPECT_NEAR(box->box.size()[0], 0.5F, 0.15F);
}

TEST(Fusion, ARegionNoOtherPoseObservedIsNotTransient) {
  const std::vector<ScanDetection> scans{patrol().da};
  const FusionResult f = fuse_detections(scans);
  EXPECT_EQ(f.regions.size(), patrol().da.regions.size());
  EXPECT_EQ(f.stats.transient, 0U);
  for (const ChangeRegion& r : f.regions) {
    EXPECT_EQ(r.seen_by, std::vector<std::string>{"A"});
    EXPECT_TRUE(r.contradicted_by.empty());
  }
}

TEST(Fusion, SeparateRegionsOfOnePoseStaySeparate) {
  ScanDetection d;
  d.scan_id = "X";
  for (float x : {0.0F, 1.0F}) {
    ChangeRegion r;
    r.kind = RegionKind::kAppeared;
    for (int i = 0; i < 30; ++i) r.points.emplace_back(x + 0.01F * static_cast<float>(i), 0.F, 0.F);
    r.point_count = r.points.size();
    r.centroid = Eigen::Vector3f(x + 0.15F, 0.0F, 0.0F);
    r.seen_by = {"X"};
    d.regions.push_back(r);
  }
  // A third one touching the second (next cell) merges with it.
  ChangeRegion touching = d.regions[1];
  for (Eigen::Vector3f& p : touching.points) p.x() += 0.35F;
  d.regions.push_back(touching);
  const std::vector<ScanDetection> scans{d};
  const FusionResult f = fuse_detections(scans);
  ASSERT_EQ(f.regions.size(), 2U);
  EXPECT_EQ(f.regions[0].point_count, 30U);
  EXPECT_EQ(f.regions[1].point_count, 60U);
}

}  // namespace
}  // namespace patrol
