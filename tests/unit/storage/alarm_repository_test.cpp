#include "storage/alarm_repository.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "core/detection/report.hpp"
#include "storage/audit_log.hpp"
#include "storage/detection_repository.hpp"
#include "storage/webhook_repository.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

std::int64_t make_model(Database& db) {
  return db.write([](SQLite::Database& c) {
    c.exec(
        "INSERT INTO models(name, status, created_at, updated_at) VALUES ('lab', 'ready', 0, 0)");
    return c.getLastInsertRowid();
  });
}

Alarm alarm_at(std::int64_t model, const char* kind, double x, double y) {
  Alarm a;
  a.model_id = model;
  a.kind = kind;
  a.centroid = {x, y, 0.4};
  a.size_m = 0.5;
  a.score = 0.93;
  return a;
}

TEST(AlarmRepository, RaisesOnceWhileOpenAtTheSamePlace) {
  TempDir dir;
  Database db(dir / "p.db");
  const auto model = make_model(db);
  AlarmRepository alarms(db);
  const RaiseResult first = alarms.raise(alarm_at(model, "appeared", 1.0, 2.0), 0.5, 100.0);
  ASSERT_TRUE(first.raised);
  ASSERT_TRUE(first.event.has_value());
  EXPECT_EQ(first.event->type, "alarm.raised");
  EXPECT_EQ(first.event->payload["id"], first.alarm.id);

  const RaiseResult near = alarms.raise(alarm_at(model, "appeared", 1.3, 2.2), 0.5, 101.0);
  EXPECT_FALSE(near.raised);
  EXPECT_EQ(near.alarm.id, first.alarm.id);

  // Another kind at the same place, or the same kind 0.6 m away, is a different alarm.
  EXPECT_TRUE(alarms.raise(alarm_at(model, "colour", 1.0, 2.0), 0.5, 102.0).raised);
  EXPECT_TRUE(alarms.raise(alarm_at(model, "appeared", 1.6, 2.0), 0.5, 103.0).raised);

  // Once acknowledged, the place may alarm again.
  alarms.acknowledge(first.alarm.id, "op", "checked", 104.0);
  EXPECT_TRUE(alarms.raise(alarm_at(model, "appeared", 1.0, 2.0), 0.5, 105.0).raised);
}

TEST(AlarmRepository, AcknowledgeRecordsWhoWhenNoteAndAudit) {
  TempDir dir;
  Database db(dir / "p.db");
  AlarmRepository alarms(db);
  const auto id = alarms.raise(alarm_at(make_model(db), "disappeared", 0, 0), 0.5, 10.0).alarm.id;
  const Alarm acked = alarms.acknowledge(id, "alice", "door was opened by cleaner", 20.0);
  EXPECT_EQ(acked.state, AlarmState::kAcknowledged);
  EXPECT_EQ(acked.acknowledged_by, "alice");
  EXPECT_DOUBLE_EQ(*acked.acknowledged_at, 20.0);
  EXPECT_EQ(acked.note, "door was opened by cleaner");

  const auto audit = AuditLog(db).list(10);
  ASSERT_EQ(audit.size(), 1U);
  EXPECT_EQ(audit[0].actor, "alice");
  EXPECT_EQ(audit[0].action, "alarm.acknowledged");
  EXPECT_EQ(audit[0].target, "alarm/" + std::to_string(id));

  try {
    alarms.acknowledge(id, "bob", "again", 21.0);
    FAIL() << "acknowledged twice";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kConstraint);
  }
  try {
    alarms.acknowledge(9999, "bob", "", 21.0);
    FAIL() << "acknowledged a missing alarm";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kNotFound);
  }
  EXPECT_EQ(alarms.resolve(id, "bob", "closed", 30.0).state, AlarmState::kResolved);
  EXPECT_EQ(AuditLog(db).list(10).size(), 2U);
}

TEST(AlarmRepository, ListsNewestFirstWithCursorAndStateFilter) {
  TempDir dir;
  Database db(dir / "p.db");
  AlarmRepository alarms(db);
  const auto model = make_model(db);
  for (int i = 0; i < 7; ++i) alarms.raise(alarm_at(model, "appeared", i * 10.0, 0), 0.5, i);
  alarms.acknowledge(3, "op", "", 50);

  auto page = alarms.list(AlarmState::kOpen, 4, std::nullopt);
  ASSERT_EQ(page.items.size(), 4U);
  EXPECT_EQ(page.items[0].id, 7);
  EXPECT_EQ(page.items[3].id, 4);
  ASSERT_TRUE(page.next_cursor.has_value());
  page = alarms.list(AlarmState::kOpen, 4, page.next_cursor);
  ASSERT_EQ(page.items.size(), 2U);  // 2 and 1; 3 is acknowledged
  EXPECT_EQ(page.items[0].id, 2);
  EXPECT_FALSE(page.next_cursor.has_value());
  EXPECT_EQ(alarms.list(std::nullopt, 100, std::nullopt).items.size(), 7U);
}

TEST(AlarmRepository, RaisedAlarmQueuesOneDeliveryPerMatchingWebhook) {
  TempDir dir;
  Database db(dir / "p.db");
  WebhookRepository hooks(db);
  hooks.create({0, "http://127.0.0.1:9/a", "whsec_a", "alarm.*", 0, true}, 0);
  hooks.create({0, "http://127.0.0.1:9/b", "whsec_b", "hardware.fault", 0, true}, 0);
  hooks.create({0, "http://127.0.0.1:9/c", "whsec_c", "*", 0, false}, 0);
  AlarmRepository alarms(db);
  alarms.raise(alarm_at(make_model(db), "appeared", 0, 0), 0.5, 10.0);
  const auto due = hooks.due(10.0, 10);
  ASSERT_EQ(due.size(), 1U);
  EXPECT_EQ(due[0].url, "http://127.0.0.1:9/a");
  EXPECT_EQ(due[0].event.type, "alarm.raised");
  EXPECT_EQ(due[0].event.payload["kind"], "appeared");
}

TEST(AlarmRepository, CarriesItsRegionsOrientedBox) {
  TempDir dir;
  Database db(dir / "p.db");
  const auto model = make_model(db);
  ChangeRegion r;
  r.box.centre = {1.5F, -0.5F, 0.4F};
  r.box.axes = (Eigen::AngleAxisf(0.6F, Eigen::Vector3f::UnitZ()) *
                Eigen::AngleAxisf(0.2F, Eigen::Vector3f::UnitX()))
                   .toRotationMatrix();
  r.box.half_extents = {0.4F, 0.2F, 0.1F};
  DetectionRepository detections(db);
  DetectionRecord det;
  det.model_id = model;
  det.patrol_id = detections.start_patrol(model, 10.0).id;
  std::vector<RegionRecord> regions = {{0, "appeared", to_json(r).dump(), {}, {}}};
  detections.insert(det, regions);

  AlarmRepository alarms(db);
  Alarm a = alarm_at(model, "appeared", 1.5, -0.5);
  a.region_id = regions[0].id;
  const RaiseResult raised = alarms.raise(a, 0.5, 100.0);
  ASSERT_TRUE(raised.alarm.box.has_value());
  // The region's box, as stored: JSON text keeps floats to their last bit.
  EXPECT_TRUE(raised.alarm.box->centre.isApprox(r.box.centre, 1e-6F));
  EXPECT_TRUE(raised.alarm.box->axes.isApprox(r.box.axes, 1e-6F));
  EXPECT_TRUE(raised.alarm.box->half_extents.isApprox(r.box.half_extents, 1e-6F));
  const nlohmann::json j = to_json(*alarms.find(raised.alarm.id));
  const Eigen::Quaternionf q(r.box.axes);
  const auto& qj = j["box"]["quaternion_wxyz"];
  // Either sign spells the rotation; the JSON's has w >= 0.
  const float sign = q.w() < 0.0F ? -1.0F : 1.0F;
  EXPECT_NEAR(qj[0].get<float>(), sign * q.w(), 1e-6F);
  EXPECT_NEAR(qj[1].get<float>(), sign * q.x(), 1e-6F);
  EXPECT_NEAR(qj[2].get<float>(), sign * q.y(), 1e-6F);
  EXPECT_NEAR(qj[3].get<float>(), sign * q.z(), 1e-6F);
  EXPECT_NEAR(j["box"]["half_extents"][0].get<float>(), 0.4F, 1e-7F);
  EXPECT_NEAR(j["box"]["rotation_row_major"][1].get<float>(), r.box.axes(0, 1), 1e-7F);
  // The alarm.raised event carries it too, and an alarm without a region has none.
  EXPECT_TRUE(raised.event->payload["box"].is_object());
  const RaiseResult bare = alarms.raise(alarm_at(model, "colour", 4.0, 4.0), 0.5, 101.0);
  EXPECT_FALSE(bare.alarm.box.has_value());
  EXPECT_TRUE(to_json(bare.alarm)["box"].is_null());
}

}  // namespace
}  // namespace patrol::storage
