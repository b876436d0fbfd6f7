#pragma once

// A router over a real database in a temp dir, with the real job pool and a small
// DaemonService whose operations are test jobs, for driving routes without sockets.

#include <condition_variable>
#include <mutex>

#include "../storage/temp_dir.hpp"
#include "api/auth.hpp"
#include "api/event_hub.hpp"
#include "api/metrics.hpp"
#include "api/problem.hpp"
#include "api/router.hpp"
#include "api/routes/routes.hpp"
#include "daemon/service/job_pool.hpp"
#include "storage/alarm_repository.hpp"
#include "storage/database.hpp"
#include "storage/token_repository.hpp"

namespace patrol::testing {

namespace http = boost::beast::http;

/// Blocks test jobs until released, so a test can fill the pool.
class Gate {
 public:
  void wait() {
    std::unique_lock lock(mutex_);
    cv_.wait(lock, [&] { return open_; });
  }
  void open() {
    {
      std::lock_guard lock(mutex_);
      open_ = true;
    }
    cv_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool open_ = false;
};

class TestDaemon : public api::DaemonService {
 public:
  explicit TestDaemon(daemon::JobPool& pool) : pool_(pool) {}
  nlohmann::json status() override { return {{"state", "test"}}; }
  void check_webhook_destination(const std::string& url) override {
    if (url.find("169.254.") != std::string::npos) {
      throw api::invalid_field("url", "link-local destination refused");
    }
  }
  std::string webhook_secret(const std::optional<std::string>& given) override {
    return given.value_or("whsec_dGVzdHNlY3JldHRlc3RzZWNyZXQ=");
  }
  std::int64_t test_webhook(const storage::Webhook&, const api::Principal&) override {
    return pool_.submit("webhook.test", {}, [](daemon::JobContext&) { return nlohmann::json{}; });
  }
  std::int64_t backup(const api::Principal&) override {
    return pool_.submit("db.backup", {}, [this](daemon::JobContext& ctx) {
      gate.wait();
      ctx.checkpoint();
      return nlohmann::json{{"ok", true}};
    });
  }
  Gate gate;

 private:
  daemon::JobPool& pool_;
};

struct ApiFixture {
  explicit ApiFixture(bool anonymous = false, api::Limits limits = {})
      : auth(tokens, anonymous), router(auth, tickets, metrics, limits) {
    api::add_all_routes(router, deps);
  }
  ~ApiFixture() {
    daemon_service.gate.open();
    pool.shutdown(std::chrono::milliseconds(2000));
  }

  /// A token of `role` stored as patrolctl stores it.
  std::string token(storage::Role role, const std::string& name) {
    const std::string t = api::generate_token();
    tokens.create(name, role, api::hash_token(t), "test", now);
    return t;
  }

  api::Response request(http::verb method, const std::string& target,
                        const std::string& bearer = {}, const std::string& body = {},
                        const std::string& content_type = "application/json") {
    api::Request req{method, target, 11};
    if (!bearer.empty()) req.set(http::field::authorization, "Bearer " + bearer);
    if (!body.empty()) {
      req.set(http::field::content_type, content_type);
      req.body() = body;
    }
    req.prepare_payload();
    return router.handle(req);
  }

  std::int64_t insert_alarm(const std::string& kind = "appeared", double x = 1.0) {
    db.write([&](SQLite::Database& tx) {
      tx.exec(
          "INSERT OR IGNORE INTO models(id, name, status, created_at, updated_at) "
          "VALUES (1, 'lab', 'ready', 0, 0)");
    });
    storage::Alarm a;
    a.model_id = 1;
    a.kind = kind;
    a.centroid = {x, 2.0, 0.5};
    a.size_m = 0.4;
    a.score = 0.9;
    return storage::AlarmRepository(db).raise(a, 0.5, now).alarm.id;
  }

  TempDir dir;
  storage::Database db{dir / "patrol.db"};
  storage::TokenRepository tokens{db};
  api::Metrics metrics;
  api::EventHub hub;
  int events_committed = 0;
  double now = 1'700'000'000.0;
  daemon::JobPool pool{db, daemon::JobPoolParams{1, 2, 7, std::chrono::milliseconds(0)},
                       [this] { return now; }, [this] { ++events_committed; }, metrics};
  TestDaemon daemon_service{pool};
  api::TicketStore tickets{std::chrono::seconds(30), 16};
  api::RouteDeps deps{db,
                      pool,
                      daemon_service,
                      metrics,
                      tickets,
                      hub,
                      [this] { ++events_committed; },
                      [this] { return now; },
                      std::nullopt};
  api::Authenticator auth;
  api::Router router;
};

inline nlohmann::json body_of(const api::Response& res) {
  return nlohmann::json::parse(res.body());
}

}  // namespace patrol::testing
