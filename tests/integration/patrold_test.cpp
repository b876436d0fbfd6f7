// The real patrold, started as a process on a free loopback port with a temporary state
// directory and driven over HTTP and websocket. Alarms are inserted through storage
// directly until the detection pipeline raises them.
#include <gtest/gtest.h>

#include <boost/beast/websocket.hpp>

#include "../support/webhook_receiver.hpp"
#include "daemon/webhooks/signature.hpp"
#include "daemon_process.hpp"
#include "storage/alarm_repository.hpp"
#include "storage/database.hpp"

namespace patrol::testing {
namespace {

namespace websocket = boost::beast::websocket;
using http::verb;

const std::string kConfig = "hardware: {mode: sim, sim: {scene: " PATROL_SOURCE_DIR
                            "/hardware/sim/scenes/paper_lab.json}}"
                            R"(
webhooks: {allow_loopback: true, poll_ms: 100, timeout_ms: 2000, backoff_initial_s: 0.2}
jobs: {workers: 1, queue: 4, shutdown_grace_ms: 2000}
)";

struct Running {
  TempDir state;
  DaemonProcess daemon{state, kConfig};
  std::string viewer, op, admin;

  Running() {
    viewer = token("viewer", "watcher");
    op = token("operator", "alice");
    admin = token("admin", "root");
    daemon.start();
  }
  std::string token(const std::string& role, const std::string& name) {
    return run_tool({PATROLCTL_BINARY, "token", "create", "--role", role, "--name", name,
                     "--state-dir", state.path().string()});
  }
  /// An alarm as the detection pipeline will raise it: through storage, with its event.
  std::int64_t raise_alarm(double x) {
    storage::Database db(daemon.database());
    db.write([](SQLite::Database& tx) {
      tx.exec(
          "INSERT OR IGNORE INTO models(id, name, status, created_at, updated_at) "
          "VALUES (1, 'paper_lab', 'ready', 0, 0)");
    });
    storage::Alarm a;
    a.model_id = 1;
    a.kind = "appeared";
    a.centroid = {x, 1.0, 0.2};
    a.size_m = 0.5;
    a.score = 0.8;
    return storage::AlarmRepository(db).raise(a, 0.3, 1000.0 + x).alarm.id;
  }
};

void expect_problem(const Reply& r, int status) {
  EXPECT_EQ(r.status, status) << r.body;
  EXPECT_EQ(r.headers.count("content-type") ? r.headers.at("content-type") : "",
            "application/problem+json")
      << r.body;
}

TEST(Patrold, HealthStatusAndAuth) {
  Running r;
  EXPECT_EQ(r.daemon.call(verb::get, "/health").status, 200);
  const auto no_token = r.daemon.call(verb::get, "/api/v1/status");
  expect_problem(no_token, 401);
  EXPECT_EQ(no_token.headers.at("www-authenticate"), "Bearer realm=\"patrold\"");
  const auto status = r.daemon.call(verb::get, "/api/v1/status", r.viewer);
  ASSERT_EQ(status.status, 200);
  EXPECT_EQ(status.json()["state"], "ready");
  EXPECT_EQ(status.json()["hardware"]["mode"], "sim");
  const auto id = r.raise_alarm(1.0);
  const auto denied = r.daemon.call(verb::post, "/api/v1/alarms/" + std::to_string(id) + "/ack",
                                    r.viewer, R"({"note":"no"})");
  expect_problem(denied, 403);
  expect_problem(r.daemon.call(verb::get, "/api/v1/webhooks", r.op), 403);
  const auto metrics = r.daemon.call(verb::get, "/metrics", r.viewer);
  EXPECT_NE(metrics.body.find("patrol_http_requests_total{"), std::string::npos);
  EXPECT_NE(metrics.body.find("patrol_alarms{state=\"open\"} 1"), std::string::npos);
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

TEST(Patrold, AckIsAuditedAndStreamedInOrder) {
  Running r;
  const auto first = r.raise_alarm(1.0);
  const auto second = r.raise_alarm(5.0);

  // Websocket with a ticket, replaying from the start.
  const auto ticket =
      r.daemon.call(verb::post, "/api/v1/events/tickets", r.viewer).json()["ticket"];
  boost::asio::io_context io;
  websocket::stream<boost::asio::ip::tcp::socket> ws(io);
  ws.next_layer().connect({boost::asio::ip::make_address("127.0.0.1"), r.daemon.port()});
  ws.handshake("127.0.0.1", "/api/v1/events?since=0&ticket=" + ticket.get<std::string>());
  auto next = [&ws] {
    boost::beast::flat_buffer b;
    ws.read(b);
    return nlohmann::json::parse(boost::beast::buffers_to_string(b.data()));
  };
  const auto e1 = next();
  const auto e2 = next();
  EXPECT_EQ(e1["type"], "alarm.raised");
  EXPECT_EQ(e1["data"]["id"], first);
  EXPECT_EQ(e2["data"]["id"], second);
  EXPECT_LT(e1["seq"].get<int>(), e2["seq"].get<int>());

  const auto ack = r.daemon.call(verb::post, "/api/v1/alarms/" + std::to_string(first) + "/ack",
                                 r.op, R"({"note":"door closed"})");
  ASSERT_EQ(ack.status, 200) << ack.body;
  const auto e3 = next();
  EXPECT_EQ(e3["type"], "alarm.acknowledged");
  EXPECT_EQ(e3["data"]["acknowledged_by"], "alice");
  EXPECT_EQ(e3["seq"].get<int>(), e2["seq"].get<int>() + 1);

  const auto audit = r.daemon.call(verb::get, "/api/v1/audit?limit=5", r.admin).json();
  ASSERT_FALSE(audit["items"].empty());
  EXPECT_EQ(audit["items"][0]["action"], "alarm.acknowledged");
  EXPECT_EQ(audit["items"][0]["actor"], "alice");
  EXPECT_EQ(audit["items"][0]["detail"]["note"], "door closed");
  const auto open = r.daemon.call(verb::get, "/api/v1/alarms?state=open", r.viewer).json();
  ASSERT_EQ(open["items"].size(), 1U);
  EXPECT_EQ(open["items"][0]["id"], second);

  // A reconnect with since= gets exactly what came after.
  const auto t2 = r.daemon.call(verb::post, "/api/v1/events/tickets", r.viewer).json()["ticket"];
  websocket::stream<boost::asio::ip::tcp::socket> again(io);
  again.next_layer().connect({boost::asio::ip::make_address("127.0.0.1"), r.daemon.port()});
  again.handshake("127.0.0.1", "/api/v1/events?since=" + std::to_string(e2["seq"].get<int>()) +
                                   "&ticket=" + t2.get<std::string>());
  boost::beast::flat_buffer b;
  again.read(b);
  EXPECT_EQ(nlohmann::json::parse(boost::beast::buffers_to_string(b.data()))["seq"], e3["seq"]);
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

TEST(Patrold, WebhookReceivesSignedAlarmAndTestDelivery) {
  Running r;
  WebhookReceiver receiver;
  const auto created = r.daemon.call(verb::post, "/api/v1/webhooks", r.admin,
                                     R"({"url": ")" + receiver.url() + R"("})");
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string secret = created.json()["secret"];
  const auto hook_id = created.json()["id"].get<int>();
  const auto alarm = r.raise_alarm(2.0);

  for (int i = 0; i < 300 && receiver.requests().empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const auto requests = receiver.requests();
  ASSERT_EQ(requests.size(), 1U);
  const auto& req = requests[0];
  const auto ts = std::stoll(req.headers.at("webhook-timestamp"));
  EXPECT_EQ(req.headers.at("webhook-signature"),
            webhooks::Signer(secret).sign(req.headers.at("webhook-id"), ts, req.body));
  const auto body = nlohmann::json::parse(req.body);
  EXPECT_EQ(body["type"], "alarm.raised");
  EXPECT_EQ(body["data"]["id"], alarm);

  nlohmann::json shown;
  for (int i = 0; i < 100; ++i) {
    shown = r.daemon.call(verb::get, "/api/v1/webhooks/" + std::to_string(hook_id), r.admin).json();
    if (!shown["deliveries"].empty() && !shown["deliveries"][0]["delivered_at"].is_null()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(shown["deliveries"].size(), 1U);
  EXPECT_EQ(shown["deliveries"][0]["last_status"], 204);
  EXPECT_FALSE(shown.contains("secret"));

  const auto test =
      r.daemon.call(verb::post, "/api/v1/webhooks/" + std::to_string(hook_id) + "/test", r.admin);
  ASSERT_EQ(test.status, 202) << test.body;
  nlohmann::json job;
  for (int i = 0; i < 300; ++i) {
    job = r.daemon.call(verb::get, test.headers.at("location"), r.viewer).json();
    if (job["state"] != "queued" && job["state"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(job["state"], "succeeded") << job.dump();
  EXPECT_EQ(job["result"]["delivered"], true);
  EXPECT_EQ(receiver.requests().size(), 2U);

  // A metadata address is refused with a clear reason.
  const auto refused = r.daemon.call(verb::post, "/api/v1/webhooks", r.admin,
                                     R"({"url": "http://169.254.169.254/latest/meta-data"})");
  expect_problem(refused, 422);
  EXPECT_NE(refused.json()["detail"].get<std::string>().find("169.254.169.254"), std::string::npos);
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

TEST(Patrold, BadInputIs4xxAndTheDaemonKeepsServing) {
  Running r;
  const std::string hooks = "/api/v1/webhooks";
  expect_problem(r.daemon.call(verb::post, hooks, r.admin, "{not json"), 400);
  expect_problem(r.daemon.call(verb::post, hooks, r.admin, R"({"url": ["x"]})"), 422);
  expect_problem(
      r.daemon.call(verb::post, hooks, r.admin, R"({"url": "http://127.0.0.1/", "x": 1})"), 422);
  expect_problem(r.daemon.call(verb::post, hooks, r.admin, std::string(2 << 20, ' ')), 413);
  expect_problem(r.daemon.call(verb::get, "/api/v1/alarms/4242", r.viewer), 404);
  expect_problem(r.daemon.call(verb::get, "/api/v1/jobs/x", r.viewer), 404);
  expect_problem(r.daemon.call(verb::post, "/api/v1/alarms/4242/ack", r.op, "{}"), 404);
  expect_problem(r.daemon.send_raw("GET /ui/../../../etc/passwd HTTP/1.1\r\nHost: x\r\n\r\n"), 400);
  expect_problem(r.daemon.send_raw("GET /ui/%2e%2e/%2e%2e/etc/passwd HTTP/1.1\r\nHost: x\r\n\r\n"),
                 400);
  expect_problem(r.daemon.send_raw("GARBAGE\r\n\r\n"), 400);
  expect_problem(r.daemon.call(verb::get, "/api/v1/events", r.viewer), 426);
  // Still serving, and nothing was stored by the bad requests.
  EXPECT_EQ(r.daemon.call(verb::get, "/health").status, 200);
  EXPECT_TRUE(r.daemon.call(verb::get, hooks, r.admin).json()["items"].empty());
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

TEST(Patrold, HeadAnswersWithTheGetsHeadersAndTheConnectionGoesOn) {
  Running r;
  // Back to back on one connection: a body sent after the HEAD's headers would be read
  // as the start of the GET's reply.
  const auto replies = r.daemon.send_raw(
      "HEAD /health HTTP/1.1\r\nHost: x\r\n\r\n"
      "GET /health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
      {true, false});
  ASSERT_EQ(replies.size(), 2U);
  EXPECT_EQ(replies[0].status, 200);
  EXPECT_TRUE(replies[0].body.empty());
  EXPECT_EQ(replies[1].status, 200);
  EXPECT_EQ(replies[1].json()["status"], "ok");
  EXPECT_EQ(replies[0].headers.at("content-length"), std::to_string(replies[1].body.size()));
  EXPECT_EQ(replies[0].headers.at("content-type"), replies[1].headers.at("content-type"));
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

TEST(Patrold, RestartKeepsStateAndUndeliveredWebhooks) {
  Running r;
  WebhookReceiver down([](const WebhookReceiver::Request&) {
    return WebhookReceiver::Answer{503, {}, {}};
  });
  const auto created =
      r.daemon.call(verb::post, "/api/v1/webhooks", r.admin, R"({"url": ")" + down.url() + R"("})");
  ASSERT_EQ(created.status, 201);
  r.raise_alarm(3.0);
  for (int i = 0; i < 300 && down.requests().empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_FALSE(down.requests().empty());
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();

  // The receiver comes back on another port; point the hook there through storage, as
  // if DNS had moved, and restart: the owed delivery goes out.
  WebhookReceiver up;
  {
    storage::Database db(r.daemon.database());
    db.write([&](SQLite::Database& tx) {
      SQLite::Statement q(tx, "UPDATE webhooks SET url = ?");
      q.bind(1, up.url());
      q.exec();
    });
  }
  r.daemon.start();
  for (int i = 0; i < 500 && up.requests().empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(up.requests().size(), 1U);
  EXPECT_EQ(nlohmann::json::parse(up.requests()[0].body)["type"], "alarm.raised");
  EXPECT_EQ(r.daemon.call(verb::get, "/api/v1/alarms", r.viewer).json()["items"].size(), 1U);
  EXPECT_EQ(r.daemon.terminate(), 0) << r.daemon.log();
}

}  // namespace
}  // namespace patrol::testing
