#include "storage/webhook_repository.hpp"

#include <gtest/gtest.h>

#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

TEST(EventFilter, MatchesExactWildcardAndLists) {
  EXPECT_TRUE(event_filter_matches("alarm.*", "alarm.raised"));
  EXPECT_FALSE(event_filter_matches("alarm.*", "alarmist"));
  EXPECT_TRUE(event_filter_matches("job.progress,hardware.fault", "hardware.fault"));
  EXPECT_FALSE(event_filter_matches("job.progress,hardware.fault", "alarm.raised"));
  EXPECT_TRUE(event_filter_matches("*", "anything"));
}

TEST(WebhookRepository, OutboxRetriesUntilDeliveredAndSurvivesReopen) {
  TempDir dir;
  std::int64_t delivery = 0;
  {
    Database db(dir / "p.db");
    WebhookRepository hooks(db);
    const Webhook hook = hooks.create({0, "http://127.0.0.1:9/h", "s", "*", 0, true}, 0);
    EventLog(db).append("hardware.fault", {{"device", "laser"}}, 5.0);
    auto due = hooks.due(5.0, 10);
    ASSERT_EQ(due.size(), 1U);
    delivery = due[0].id;
    hooks.mark_failed(delivery, "connection refused", std::nullopt, 7.0);
    EXPECT_TRUE(hooks.due(6.9, 10).empty());
    EXPECT_DOUBLE_EQ(*hooks.next_due(), 7.0);
    EXPECT_EQ(hooks.recent(hook.id, 5)[0].last_error, "connection refused");
  }
  Database db(dir / "p.db");  // a restart: the owed delivery is still owed
  WebhookRepository hooks(db);
  auto due = hooks.due(7.0, 10);
  ASSERT_EQ(due.size(), 1U);
  EXPECT_EQ(due[0].id, delivery);
  EXPECT_EQ(due[0].attempts, 1);
  hooks.mark_delivered(delivery, 204, 8.0);
  EXPECT_TRUE(hooks.due(100.0, 10).empty());
  EXPECT_FALSE(hooks.next_due().has_value());
  const auto recent = hooks.recent(due[0].webhook_id, 5);
  EXPECT_EQ(recent[0].attempts, 2);
  EXPECT_EQ(recent[0].last_status, 204);
}

TEST(WebhookRepository, RemovingAWebhookDropsWhatItOwed) {
  TempDir dir;
  Database db(dir / "p.db");
  WebhookRepository hooks(db);
  const auto id = hooks.create({0, "http://127.0.0.1:9/h", "s", "*", 0, true}, 0).id;
  EventLog(db).append("alarm.raised", {{"id", 1}}, 1.0);
  EXPECT_TRUE(hooks.remove(id));
  EXPECT_FALSE(hooks.remove(id));
  EXPECT_TRUE(hooks.due(10.0, 10).empty());
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(EventLog, SinceReturnsWhatAClientMissedInOrder) {
  TempDir dir;
  Database db(dir / "p.db");
  EventLog events(db);
  for (int i = 0; i < 5; ++i) events.append("job.progress", {{"i", i}}, i);
  const auto missed = events.since(2, 100);
  ASSERT_EQ(missed.size(), 3U);
  EXPECT_EQ(missed[0].seq, 3);
  EXPECT_EQ(missed[2].payload["i"], 4);
  EXPECT_EQ(events.last_seq(), 5);
  EXPECT_EQ(events.since(0, 2).size(), 2U);
}

}  // namespace
}  // namespace patrol::storage
