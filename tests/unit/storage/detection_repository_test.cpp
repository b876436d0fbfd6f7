#include "storage/detection_repository.hpp"

#include <gtest/gtest.h>

#include "storage/event_log.hpp"
#include "storage/model_repository.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

TEST(DetectionRepository, DetectionWithRegionsCommitsTogetherAndAnnouncesItself) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  DetectionRepository detections(db);
  EventLog events(db);
  const std::int64_t model = models.create("lab", "{}", 0.0).id;
  const PatrolRecord patrol = detections.start_patrol(model, 1.0);
  EXPECT_EQ(patrol.state, PatrolState::kRunning);

  DetectionRecord d;
  d.model_id = model;
  d.patrol_id = patrol.id;
  d.registration_json = R"({"trusted":true,"inliers":212})";
  d.created_at = 2.0;
  d.cloud = {'p', 'l', 'y'};
  std::vector<RegionRecord> regions{{0, "appeared", R"({"size_m":0.4})", {1, 2}, {3}},
                                    {0, "colour", R"({"size_m":0.7})", {}, {}}};
  const DetectionRecord stored = detections.insert(d, regions);
  EXPECT_GT(stored.id, 0);
  EXPECT_GT(regions[0].id, 0);
  EXPECT_EQ(regions[1].id, regions[0].id + 1);

  const DetectionRecord back = *detections.find(stored.id);
  EXPECT_EQ(back.outcome, DetectionOutcome::kDetected);
  EXPECT_EQ(back.registration_json, d.registration_json);
  EXPECT_TRUE(back.cloud.empty());  // find() leaves the cloud out
  EXPECT_TRUE(back.has_cloud);
  EXPECT_EQ(*detections.cloud(stored.id), d.cloud);
  const auto listed = detections.regions(stored.id);
  ASSERT_EQ(listed.size(), 2U);
  EXPECT_EQ(listed[1].kind, "colour");
  EXPECT_TRUE(listed[0].current_crop.empty());  // regions() leaves the crops out
  const RegionRecord first = *detections.region(regions[0].id);
  EXPECT_EQ(first.current_crop, (std::vector<std::uint8_t>{1, 2}));
  EXPECT_EQ(first.reference_crop, (std::vector<std::uint8_t>{3}));
  EXPECT_EQ(detections.of_patrol(patrol.id).size(), 1U);

  const auto log = events.since(0, 100);
  ASSERT_EQ(log.size(), 2U);
  EXPECT_EQ(log[0].type, "patrol.started");
  EXPECT_EQ(log[1].type, "detection.finished");
  EXPECT_EQ(log[1].payload["regions"], 2);
  EXPECT_EQ(log[1].payload["registration"]["inliers"], 212);
}

TEST(DetectionRepository, LocalisationFailureHasNoCloudAndAPatrolEndsOnce) {
  TempDir dir;
  Database db(dir / "p.db");
  const std::int64_t model = ModelRepository(db).create("lab", "{}", 0.0).id;
  DetectionRepository detections(db);
  const PatrolRecord patrol = detections.start_patrol(model, 1.0);
  DetectionRecord d;
  d.model_id = model;
  d.patrol_id = patrol.id;
  d.outcome = DetectionOutcome::kLocalisationFailed;
  d.registration_json = R"({"trusted":false,"reason":"too few inliers"})";
  std::vector<RegionRecord> none;
  const DetectionRecord stored = detections.insert(d, none);
  EXPECT_FALSE(detections.cloud(stored.id).has_value());
  EXPECT_FALSE(detections.find(stored.id)->has_cloud);
  EXPECT_EQ(to_json(*detections.find(stored.id))["outcome"], "localisation_failed");

  const PatrolRecord finished = detections.end_patrol(patrol.id, PatrolState::kFinished, 3.0);
  EXPECT_EQ(finished.state, PatrolState::kFinished);
  EXPECT_DOUBLE_EQ(finished.finished_at.value_or(0.0), 3.0);
  try {
    detections.end_patrol(patrol.id, PatrolState::kFailed, 4.0);
    FAIL() << "a finished patrol failed afterwards";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kConstraint);
    EXPECT_NE(std::string(e.what()).find("finished"), std::string::npos) << e.what();
  }
  EXPECT_THROW(detections.end_patrol(patrol.id + 9, PatrolState::kFinished, 4.0), StorageError);
}

TEST(DetectionRepository, RemovingTheModelRemovesItsDetectionsAndRegions) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  DetectionRepository detections(db);
  const std::int64_t model = models.create("lab", "{}", 0.0).id;
  DetectionRecord d;
  d.model_id = model;
  d.registration_json = "{}";
  std::vector<RegionRecord> regions{{0, "disappeared", "{}", {7}, {8}}};
  const DetectionRecord stored = detections.insert(d, regions);
  models.remove(model);
  EXPECT_FALSE(detections.find(stored.id).has_value());
  EXPECT_FALSE(detections.region(regions[0].id).has_value());
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(DetectionRepository, ADetectionOfAnUnknownModelIsRefusedWhole) {
  TempDir dir;
  Database db(dir / "p.db");
  DetectionRepository detections(db);
  DetectionRecord d;
  d.model_id = 42;
  d.registration_json = "{}";
  std::vector<RegionRecord> regions{{0, "appeared", "{}", {}, {}}};
  EXPECT_THROW(detections.insert(d, regions), StorageError);
  const std::int64_t rows = db.read([](SQLite::Database& c) {
    return c
        .execAndGet(
            "SELECT (SELECT count(*) FROM detections) + (SELECT count(*) FROM "
            "regions) + (SELECT count(*) FROM events)")
        .getInt64();
  });
  EXPECT_EQ(rows, 0);
}

TEST(DetectionRepository, PatrolsAreListedNewestFirstPageByPageAndByState) {
  TempDir dir;
  Database db(dir / "p.db");
  DetectionRepository detections(db);
  const std::int64_t model = ModelRepository(db).create("lab", "{}", 0.0).id;
  std::vector<std::int64_t> ids;
  for (int k = 0; k < 5; ++k) ids.push_back(detections.start_patrol(model, 10.0 + k).id);
  detections.end_patrol(ids[1], PatrolState::kFinished, 20.0);
  detections.end_patrol(ids[3], PatrolState::kFailed, 21.0);

  const auto first = detections.list_patrols(2, std::nullopt);
  ASSERT_EQ(first.items.size(), 2U);
  EXPECT_EQ(first.items[0].id, ids[4]);
  EXPECT_EQ(first.items[1].id, ids[3]);
  EXPECT_EQ(first.items[1].state, PatrolState::kFailed);
  EXPECT_DOUBLE_EQ(*first.items[1].finished_at, 21.0);
  ASSERT_TRUE(first.next_cursor);
  const auto second = detections.list_patrols(2, first.next_cursor);
  ASSERT_EQ(second.items.size(), 2U);
  EXPECT_EQ(second.items[0].id, ids[2]);
  EXPECT_EQ(second.items[1].id, ids[1]);
  const auto last = detections.list_patrols(2, second.next_cursor);
  ASSERT_EQ(last.items.size(), 1U);
  EXPECT_EQ(last.items[0].id, ids[0]);
  EXPECT_DOUBLE_EQ(last.items[0].created_at, 10.0);
  EXPECT_FALSE(last.items[0].finished_at);
  EXPECT_FALSE(last.next_cursor);

  const auto running = detections.list_patrols(10, std::nullopt, PatrolState::kRunning);
  ASSERT_EQ(running.items.size(), 3U);
  EXPECT_EQ(running.items[0].id, ids[4]);
  EXPECT_EQ(running.items[1].id, ids[2]);
  EXPECT_EQ(running.items[2].id, ids[0]);
  const auto finished = detections.list_patrols(10, std::nullopt, PatrolState::kFinished);
  ASSERT_EQ(finished.items.size(), 1U);
  EXPECT_EQ(finished.items[0].id, ids[1]);
}

}  // namespace
}  // namespace patrol::storage
