#include "daemon/webhooks/dispatcher.hpp"

#include <gtest/gtest.h>

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/use_future.hpp>
#include <chrono>

#include "../../../support/webhook_receiver.hpp"
#include "../../storage/temp_dir.hpp"
#include "daemon/webhooks/signature.hpp"
#include "storage/alarm_repository.hpp"

namespace patrol::webhooks {
namespace {

using patrol::testing::TempDir;
using patrol::testing::WebhookReceiver;
using Answer = WebhookReceiver::Answer;

constexpr const char* kSecret = "whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw";

struct Fixture {
  TempDir dir;
  storage::Database db{dir / "p.db"};
  storage::WebhookRepository hooks{db};
  boost::asio::io_context io;
  double now = 1000.0;
  DispatcherParams params;
  DestinationPolicy policy{{}, {}, true};

  Fixture() {
    params.timeout = std::chrono::milliseconds(500);
    params.backoff_initial_s = 5.0;
  }

  std::int64_t subscribe(const std::string& url) {
    return hooks.create({0, url, kSecret, "alarm.*", 0, true}, now).id;
  }
  /// Runs the dispatcher until `done` holds or `limit` passes.
  void run_until(Dispatcher& d, const std::function<bool()>& done,
                 std::chrono::milliseconds limit = std::chrono::milliseconds(5000)) {
    io.restart();
    d.start();
    const auto end = std::chrono::steady_clock::now() + limit;
    while (!done() && std::chrono::steady_clock::now() < end) {
      io.run_for(std::chrono::milliseconds(20));
    }
    d.stop();
    io.run_for(std::chrono::milliseconds(200));
  }
};

void queue_event(storage::Database& db, double now) {
  storage::EventLog(db).append("alarm.raised", {{"id", 7}, {"kind", "appeared"}}, now);
}

TEST(Dispatcher, DeliversSignedRequestsAndMarksThem) {
  Fixture f;
  WebhookReceiver receiver;
  const auto hook = f.subscribe(receiver.url());
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].delivered_at.has_value(); });

  const auto requests = receiver.requests();
  ASSERT_EQ(requests.size(), 1U);
  const auto& r = requests[0];
  EXPECT_EQ(r.target, "/hook");
  EXPECT_EQ(r.headers.at("content-type"), "application/json");
  const std::int64_t ts = std::stoll(r.headers.at("webhook-timestamp"));
  EXPECT_EQ(ts, 1000);
  // The receiver's check, done as a receiver would with only the secret.
  EXPECT_EQ(r.headers.at("webhook-signature"),
            Signer(kSecret).sign(r.headers.at("webhook-id"), ts, r.body));
  const auto body = nlohmann::json::parse(r.body);
  EXPECT_EQ(body["type"], "alarm.raised");
  EXPECT_EQ(body["data"]["kind"], "appeared");
  EXPECT_EQ(body["timestamp"], "1970-01-01T00:16:40Z");
  const auto delivery = f.hooks.recent(hook, 1)[0];
  EXPECT_EQ(delivery.last_status, 204);
  EXPECT_TRUE(f.hooks.due(1e12, 10).empty());
}

TEST(Dispatcher, FailureIsRetriedWithBackoffAndTheSameId) {
  Fixture f;
  int calls = 0;
  WebhookReceiver receiver([&](const WebhookReceiver::Request&) {
    return Answer{++calls == 1 ? 503 : 200, {}, {}};
  });
  const auto hook = f.subscribe(receiver.url());
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].attempts == 1; });
  auto delivery = f.hooks.recent(hook, 1)[0];
  EXPECT_EQ(delivery.last_status, 503);
  EXPECT_EQ(delivery.last_error, "receiver answered HTTP 503");
  EXPECT_DOUBLE_EQ(delivery.next_attempt_at, 1005.0);  // backoff_initial_s after "now"

  f.now = 1005.0;
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].delivered_at.has_value(); });
  delivery = f.hooks.recent(hook, 1)[0];
  EXPECT_EQ(delivery.attempts, 2);
  const auto requests = receiver.requests();
  ASSERT_EQ(requests.size(), 2U);
  EXPECT_EQ(requests[0].headers.at("webhook-id"), requests[1].headers.at("webhook-id"));
}

TEST(Dispatcher, RedirectsAreNotFollowed) {
  Fixture f;
  WebhookReceiver elsewhere;
  WebhookReceiver receiver([&](const WebhookReceiver::Request&) {
    return Answer{302, {}, elsewhere.url()};
  });
  const auto hook = f.subscribe(receiver.url());
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].attempts == 1; });
  EXPECT_EQ(f.hooks.recent(hook, 1)[0].last_error, "receiver answered a redirect (not followed)");
  EXPECT_TRUE(elsewhere.requests().empty());
}

TEST(Dispatcher, SlowReceiverIsCutOffAtTheTimeout) {
  Fixture f;
  WebhookReceiver receiver([](const WebhookReceiver::Request&) {
    return Answer{200, std::chrono::milliseconds(2000), {}};
  });
  const auto hook = f.subscribe(receiver.url());
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  const auto start = std::chrono::steady_clock::now();
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].attempts == 1; });
  const auto took = std::chrono::steady_clock::now() - start;
  const auto delivery = f.hooks.recent(hook, 1)[0];
  EXPECT_FALSE(delivery.delivered_at.has_value());
  EXPECT_EQ(delivery.last_error, "timed out after 500 ms");
  // Timeout 500 ms plus the loop's 20 ms slices and the stop: well under the 2 s delay.
  EXPECT_LT(took, std::chrono::milliseconds(1500));
}

TEST(Dispatcher, RefusedDestinationIsRecordedWithoutConnecting) {
  Fixture f;
  f.policy.allow_loopback = false;
  WebhookReceiver receiver;
  const auto hook = f.subscribe(receiver.url());
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].attempts == 1; });
  EXPECT_NE(f.hooks.recent(hook, 1)[0].last_error->find("loopback is not allowed"),
            std::string::npos);
  EXPECT_TRUE(receiver.requests().empty());
}

TEST(Dispatcher, ReceiverDownIsAFailureThatStaysOwed) {
  Fixture f;
  unsigned short port = 0;
  {
    WebhookReceiver gone;
    port = gone.port();
  }
  const auto hook = f.subscribe("http://127.0.0.1:" + std::to_string(port) + "/hook");
  queue_event(f.db, f.now);
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  f.run_until(d, [&] { return f.hooks.recent(hook, 1)[0].attempts == 1; });
  const auto delivery = f.hooks.recent(hook, 1)[0];
  EXPECT_FALSE(delivery.delivered_at.has_value());
  EXPECT_EQ(delivery.last_error, "Connection refused");
  EXPECT_EQ(f.hooks.due(delivery.next_attempt_at, 10).size(), 1U);
}

TEST(Dispatcher, BackoffGrowsAndIsCapped) {
  Fixture f;
  f.params.backoff_initial_s = 2;
  f.params.backoff_max_s = 60;
  Dispatcher d(f.io, f.hooks, f.policy, f.params, [&] { return f.now; });
  EXPECT_DOUBLE_EQ(d.backoff_s(1), 2);
  EXPECT_DOUBLE_EQ(d.backoff_s(2), 4);
  EXPECT_DOUBLE_EQ(d.backoff_s(5), 32);
  EXPECT_DOUBLE_EQ(d.backoff_s(6), 60);
  EXPECT_DOUBLE_EQ(d.backoff_s(40), 60);
}

}  // namespace
}  // namespace patrol::webhooks
