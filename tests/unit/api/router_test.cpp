#include "api/router.hpp"

#include <gtest/gtest.h>

#include <set>

#include "api_fixture.hpp"
#include "storage/audit_log.hpp"

namespace patrol::api {
namespace {

using patrol::testing::ApiFixture;
using patrol::testing::body_of;
using storage::Role;

void expect_problem(const Response& res, http::status status, const std::string& slug) {
  EXPECT_EQ(res.result(), status) << res.body();
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");
  const auto p = body_of(res);
  EXPECT_EQ(p["type"], "urn:patrold:problem:" + slug);
  EXPECT_EQ(p["status"], static_cast<int>(status));
  EXPECT_FALSE(p["detail"].get<std::string>().empty());
}

TEST(Router, HealthNeedsNoToken) {
  ApiFixture f;
  const auto res = f.request(http::verb::get, "/health");
  EXPECT_EQ(res.result(), http::status::ok);
  EXPECT_EQ(body_of(res)["status"], "ok");
}

TEST(Router, MissingTokenIs401WithChallenge) {
  ApiFixture f;
  const auto res = f.request(http::verb::get, "/api/v1/alarms");
  expect_problem(res, http::status::unauthorized, "unauthorized");
  EXPECT_EQ(res[http::field::www_authenticate], "Bearer realm=\"patrold\"");
}

TEST(Router, UnknownTokenIs401InvalidToken) {
  ApiFixture f;
  f.token(Role::kAdmin, "root");
  const auto res = f.request(http::verb::get, "/api/v1/alarms", generate_token());
  expect_problem(res, http::status::unauthorized, "unauthorized");
  EXPECT_NE(std::string(res[http::field::www_authenticate]).find("invalid_token"),
            std::string::npos);
}

TEST(Router, RevokedTokenIs401) {
  ApiFixture f;
  const auto t = f.token(Role::kViewer, "v");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms", t).result(), http::status::ok);
  f.tokens.revoke("v", "test", f.now);
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms", t).result(), http::status::unauthorized);
}

TEST(Router, ViewerCannotAckIs403) {
  ApiFixture f;
  const auto viewer = f.token(Role::kViewer, "viewer");
  const auto id = f.insert_alarm();
  const auto res = f.request(http::verb::post, "/api/v1/alarms/" + std::to_string(id) + "/ack",
                             viewer, R"({"note":"x"})");
  expect_problem(res, http::status::forbidden, "forbidden");
  EXPECT_NE(std::string(res[http::field::www_authenticate]).find("insufficient_scope"),
            std::string::npos);
  EXPECT_EQ(body_of(res)["required_role"], "operator");
  EXPECT_EQ(storage::AlarmRepository(f.db).find(id)->state, storage::AlarmState::kOpen);
}

TEST(Router, AnonymousOnlyWhileNoTokenExists) {
  ApiFixture f(/*anonymous=*/true);
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms").result(), http::status::ok);
  f.token(Role::kViewer, "first");
  EXPECT_EQ(f.request(http::verb::get, "/api/v1/alarms").result(), http::status::unauthorized);
}

TEST(Router, AckIsAuditedAndAnnounced) {
  ApiFixture f;
  const auto op = f.token(Role::kOperator, "alice");
  const auto id = f.insert_alarm();
  const int before = f.events_committed;
  const auto res = f.request(http::verb::post, "/api/v1/alarms/" + std::to_string(id) + "/ack", op,
                             R"({"note":"door closed again"})");
  ASSERT_EQ(res.result(), http::status::ok) << res.body();
  const auto alarm = body_of(res);
  EXPECT_EQ(alarm["state"], "acknowledged");
  EXPECT_EQ(alarm["acknowledged_by"], "alice");
  EXPECT_EQ(alarm["note"], "door closed again");
  EXPECT_EQ(f.events_committed, before + 1);
  const auto audit = storage::AuditLog(f.db).list(10);
  ASSERT_FALSE(audit.empty());
  EXPECT_EQ(audit[0].actor, "alice");
  EXPECT_EQ(audit[0].target, "alarm/" + std::to_string(id));
  // A second ack conflicts with the state, it does not pass silently.
  expect_problem(f.request(http::verb::post, "/api/v1/alarms/" + std::to_string(id) + "/ack", op),
                 http::status::conflict, "conflict");
}

TEST(Router, AlarmListFiltersAndPages) {
  ApiFixture f;
  const auto v = f.token(Role::kViewer, "v");
  const auto op = f.token(Role::kOperator, "o");
  std::vector<std::int64_t> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(f.insert_alarm("appeared", 10.0 * i));
  f.request(http::verb::post, "/api/v1/alarms/" + std::to_string(ids[0]) + "/ack", op);

  auto page = body_of(f.request(http::verb::get, "/api/v1/alarms?state=open&limit=3", v));
  ASSERT_EQ(page["items"].size(), 3U);
  EXPECT_EQ(page["items"][0]["id"], ids[4]);  // newest first
  ASSERT_TRUE(page["next_cursor"].is_string());
  page = body_of(f.request(
      http::verb::get,
      "/api/v1/alarms?state=open&limit=3&cursor=" + page["next_cursor"].get<std::string>(), v));
  ASSERT_EQ(page["items"].size(), 1U);  // 4 open in all
  EXPECT_EQ(page["items"][0]["id"], ids[1]);
  EXPECT_TRUE(page["next_cursor"].is_null());

  expect_problem(f.request(http::verb::get, "/api/v1/alarms?state=bogus", v),
                 http::status::bad_request, "bad-request");
  expect_problem(f.request(http::verb::get, "/api/v1/alarms?limit=0", v), http::status::bad_request,
                 "bad-request");
  expect_problem(f.request(http::verb::get, "/api/v1/alarms?limit=100000", v),
                 http::status::bad_request, "bad-request");
  // Bytes that are not UTF-8 in a parameter still give a JSON problem (found by fuzzing).
  expect_problem(f.request(http::verb::get, "/api/v1/alarms?state=%FF", v),
                 http::status::bad_request, "bad-request");
  expect_problem(f.request(http::verb::get, "/api/v1/alarms?limit=abc", v),
                 http::status::bad_request, "bad-request");
}

TEST(Router, UnknownIdsAre404) {
  ApiFixture f;
  const auto admin = f.token(Role::kAdmin, "a");
  for (const char* target :
       {"/api/v1/alarms/999", "/api/v1/alarms/abc", "/api/v1/alarms/-1", "/api/v1/jobs/42",
        "/api/v1/webhooks/7", "/api/v1/nothing", "/api/v1/alarms/%FF%FE"}) {
    expect_problem(f.request(http::verb::get, target, admin), http::status::not_found, "not-found");
  }
  expect_problem(f.request(http::verb::post, "/api/v1/alarms/999/ack", admin),
                 http::status::not_found, "not-found");
}

TEST(Router, WrongMethodIs405WithAllow) {
  ApiFixture f;
  const auto res = f.request(http::verb::put, "/api/v1/alarms");
  expect_problem(res, http::status::method_not_allowed, "method-not-allowed");
  EXPECT_EQ(res[http::field::allow], "GET, HEAD");
  // A route of POST alone refuses HEAD as it refuses GET.
  const auto head = f.request(http::verb::head, "/api/v1/events/tickets");
  EXPECT_EQ(head.result(), http::status::method_not_allowed);
  EXPECT_EQ(head[http::field::allow], "POST");
  EXPECT_TRUE(head.body().empty());
}

TEST(Router, BadBodiesAre4xxNamingTheProblem) {
  ApiFixture f;
  const auto admin = f.token(Role::kAdmin, "a");
  const std::string hooks = "/api/v1/webhooks";
  expect_problem(f.request(http::verb::post, hooks, admin, "{\"url\": "), http::status::bad_request,
                 "bad-request");
  expect_problem(f.request(http::verb::post, hooks, admin, "[1,2]"),
                 http::status::unprocessable_entity, "invalid-body");
  auto res = f.request(http::verb::post, hooks, admin, R"({"url": 42})");
  expect_problem(res, http::status::unprocessable_entity, "invalid-field");
  EXPECT_EQ(body_of(res)["field"], "url");
  res = f.request(http::verb::post, hooks, admin,
                  R"({"url": "http://127.0.0.1/h", "evnt_types": "*"})");
  expect_problem(res, http::status::unprocessable_entity, "invalid-field");
  EXPECT_EQ(body_of(res)["field"], "evnt_types");
  res = f.request(http::verb::post, hooks, admin,
                  R"({"url": "http://127.0.0.1/h", "event_types": "al*rm"})");
  EXPECT_EQ(body_of(res)["field"], "event_types");
  expect_problem(f.request(http::verb::post, hooks, admin, R"({"url":"x"})", "text/plain"),
                 http::status::unsupported_media_type, "unsupported-media-type");
  res = f.request(http::verb::post, hooks, admin, R"({"url": "http://169.254.169.254/latest"})");
  expect_problem(res, http::status::unprocessable_entity, "invalid-field");
  // A number no double holds (found by fuzzing).
  expect_problem(f.request(http::verb::post, hooks, admin, R"({"url": 1e999})"),
                 http::status::bad_request, "bad-request");
  // Nesting past the limit is refused before a tree is built.
  const std::string deep = "{\"url\":" + std::string(100, '[') + std::string(100, ']') + "}";
  expect_problem(f.request(http::verb::post, hooks, admin, deep), http::status::bad_request,
                 "bad-request");
  EXPECT_TRUE(storage::WebhookRepository(f.db).list().empty());
}

TEST(Router, WebhookSecretIsShownOnlyAtCreation) {
  ApiFixture f;
  const auto admin = f.token(Role::kAdmin, "a");
  const auto created = f.request(http::verb::post, "/api/v1/webhooks", admin,
                                 R"({"url": "http://127.0.0.1:9/h", "event_types": "alarm.*"})");
  ASSERT_EQ(created.result(), http::status::created) << created.body();
  const auto hook = body_of(created);
  EXPECT_TRUE(hook.contains("secret"));
  EXPECT_EQ(created[http::field::location],
            "/api/v1/webhooks/" + std::to_string(hook["id"].get<int>()));
  const std::string location(created[http::field::location]);
  const auto shown = body_of(f.request(http::verb::get, location, admin));
  EXPECT_FALSE(shown.contains("secret"));
  EXPECT_TRUE(shown["deliveries"].is_array());
  const auto listed = body_of(f.request(http::verb::get, "/api/v1/webhooks", admin));
  ASSERT_EQ(listed["items"].size(), 1U);
  EXPECT_FALSE(listed["items"][0].contains("secret"));
  EXPECT_EQ(f.request(http::verb::delete_, location, admin).result(), http::status::no_content);
  EXPECT_EQ(f.request(http::verb::delete_, location, admin).result(), http::status::not_found);
}

TEST(Router, WebhooksNeedAdmin) {
  ApiFixture f;
  const auto op = f.token(Role::kOperator, "o");
  expect_problem(f.request(http::verb::get, "/api/v1/webhooks", op), http::status::forbidden,
                 "forbidden");
}

TEST(Router, FullJobQueueIs503WithRetryAfter) {
  ApiFixture f;  // 1 worker, queue of 2
  const auto admin = f.token(Role::kAdmin, "a");
  std::vector<std::int64_t> jobs;
  for (int i = 0; i < 3; ++i) {  // one runs, two wait
    const auto res = f.request(http::verb::post, "/api/v1/db/backup", admin);
    ASSERT_EQ(res.result(), http::status::accepted) << res.body();
    jobs.push_back(body_of(res)["job_id"].get<std::int64_t>());
    if (i == 0) {  // wait until the first is running, so the queue holds exactly two
      for (int k = 0; k < 200 && f.pool.stats().running == 0; ++k) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
  }
  const auto full = f.request(http::verb::post, "/api/v1/db/backup", admin);
  expect_problem(full, http::status::service_unavailable, "busy");
  EXPECT_EQ(full[http::field::retry_after], "7");

  // Cancelling a queued job ends it at once; the running one stops at its checkpoint.
  auto res = f.request(http::verb::delete_, "/api/v1/jobs/" + std::to_string(jobs[2]), admin);
  EXPECT_EQ(res.result(), http::status::accepted);
  EXPECT_EQ(body_of(res)["state"], "cancelled");
  res = f.request(http::verb::delete_, "/api/v1/jobs/" + std::to_string(jobs[0]), admin);
  EXPECT_EQ(res.result(), http::status::accepted);
  f.daemon_service.gate.open();
  for (int k = 0; k < 400; ++k) {
    const auto s = body_of(
        f.request(http::verb::get, "/api/v1/jobs/" + std::to_string(jobs[1]), admin))["state"];
    if (s == "succeeded") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(body_of(f.request(http::verb::get, "/api/v1/jobs/" + std::to_string(jobs[0]),
                              admin))["state"],
            "cancelled");
  EXPECT_EQ(body_of(f.request(http::verb::get, "/api/v1/jobs/" + std::to_string(jobs[1]),
                              admin))["state"],
            "succeeded");
  expect_problem(f.request(http::verb::delete_, "/api/v1/jobs/" + std::to_string(jobs[1]), admin),
                 http::status::conflict, "conflict");
  const auto list = body_of(f.request(http::verb::get, "/api/v1/jobs?state=cancelled", admin));
  EXPECT_EQ(list["items"].size(), 2U);
}

TEST(Router, HeadIsEveryGetRouteWithoutTheBody) {
  ApiFixture f;
  const auto viewer = f.token(Role::kViewer, "v");
  const auto id = f.insert_alarm();
  for (const std::string& target : {std::string("/health"), "/api/v1/alarms/" + std::to_string(id)}) {
    const auto get = f.request(http::verb::get, target, viewer);
    const auto head = f.request(http::verb::head, target, viewer);
    EXPECT_EQ(get.result(), http::status::ok) << target;
    EXPECT_EQ(head.result(), http::status::ok) << target;
    EXPECT_FALSE(get.body().empty()) << target;
    EXPECT_TRUE(head.body().empty()) << target;
    EXPECT_EQ(head[http::field::content_length], std::to_string(get.body().size())) << target;
    EXPECT_EQ(head[http::field::content_type], get[http::field::content_type]) << target;
  }
  // Errors too: the status and headers of the GET's problem, no body.
  const auto missing = f.request(http::verb::head, "/api/v1/alarms/4242", viewer);
  EXPECT_EQ(missing.result(), http::status::not_found);
  EXPECT_EQ(missing[http::field::content_type], "application/problem+json");
  EXPECT_TRUE(missing.body().empty());
  // The same role as the GET.
  EXPECT_EQ(f.request(http::verb::head, "/api/v1/alarms").result(), http::status::unauthorized);
}

TEST(Router, PathTraversalNeverReachesAHandler) {
  ApiFixture f(true);
  for (const char* target :
       {"/ui/../../etc/passwd", "/ui/%2e%2e/%2e%2e/etc/passwd", "/api/v1/../../etc/passwd",
        "/ui/..%2f..%2fetc%2fpasswd", "/ui/%00", "/ui/a%zz"}) {
    const auto res = f.request(http::verb::get, target);
    EXPECT_GE(res.result_int(), 400U) << target;
    EXPECT_LT(res.result_int(), 500U) << target;
    EXPECT_EQ(res[http::field::content_type], "application/problem+json") << target;
  }
}

TEST(Router, TicketsAreSingleUse) {
  ApiFixture f;
  const auto v = f.token(Role::kViewer, "v");
  const auto issued = f.request(http::verb::post, "/api/v1/events/tickets", v);
  ASSERT_EQ(issued.result(), http::status::created);
  const std::string ticket = body_of(issued)["ticket"];
  Request ws{http::verb::get, "/api/v1/events?since=3&ticket=" + ticket, 11};
  auto first = f.router.accept_websocket(ws, 0);
  ASSERT_TRUE(std::holds_alternative<WebsocketGrant>(first));
  EXPECT_EQ(std::get<WebsocketGrant>(first).principal.name, "v");
  EXPECT_EQ(std::get<WebsocketGrant>(first).since, 3);
  auto second = f.router.accept_websocket(ws, 0);
  ASSERT_TRUE(std::holds_alternative<Response>(second));
  EXPECT_EQ(std::get<Response>(second).result(), http::status::unauthorized);
  // A token in the URL is refused outright, and a full house is 503.
  Request leaky{http::verb::get, "/api/v1/events?token=" + v, 11};
  EXPECT_EQ(std::get<Response>(f.router.accept_websocket(leaky, 0)).result(),
            http::status::bad_request);
  const std::string t2 =
      body_of(f.request(http::verb::post, "/api/v1/events/tickets", v))["ticket"];
  Request crowded{http::verb::get, "/api/v1/events?ticket=" + t2, 11};
  EXPECT_EQ(std::get<Response>(f.router.accept_websocket(crowded, 64)).result(),
            http::status::service_unavailable);
}

/// "/api/v1/alarms/{id}" and "/ui/{path...}" as OpenAPI writes them.
std::string openapi_path(std::string pattern) {
  const auto rest = pattern.find("...}");
  if (rest != std::string::npos) pattern.erase(rest, 3);
  return pattern;
}

TEST(OpenApi, DocumentsEveryRouteAndNothingElse) {
  ApiFixture f;
  api::RouteDeps deps = f.deps;
  deps.web_root = f.dir.path();  // the static routes too
  Metrics metrics;
  Router router(f.auth, f.tickets, metrics, {});
  add_all_routes(router, deps);

  const auto doc = nlohmann::json::parse(openapi_document());
  EXPECT_EQ(doc["openapi"].get<std::string>().substr(0, 2), "3.");
  std::set<std::pair<std::string, std::string>> routed;
  for (const Route& r : router.routes()) {
    std::string method(http::to_string(r.method));
    for (auto& c : method) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    routed.insert({openapi_path(r.pattern), method});
    const auto& op = doc["paths"][openapi_path(r.pattern)][method];
    ASSERT_TRUE(op.is_object()) << method << " " << r.pattern << " is not in openapi.json";
    // The document's role matches the route's: public routes say security: [].
    if (r.role) {
      EXPECT_EQ(op.value("x-required-role", ""), storage::to_string(*r.role)) << r.pattern;
    } else {
      EXPECT_TRUE(op.contains("security") && op["security"].empty()) << r.pattern;
    }
  }
  for (const auto& [path, item] : doc["paths"].items()) {
    for (const auto& [method, op] : item.items()) {
      EXPECT_TRUE(routed.count({path, method}))
          << method << " " << path << " is documented but not routed";
    }
  }
}

TEST(Router, MetricsCountRequestsByRoutePattern) {
  ApiFixture f(true);
  f.request(http::verb::get, "/health");
  f.request(http::verb::get, "/api/v1/alarms/12345");
  const std::string text = f.request(http::verb::get, "/metrics").body();
  EXPECT_NE(text.find(R"(patrol_http_requests_total{method="GET",route="/health",status="200"} 1)"),
            std::string::npos)
      << text;
  // The id is not a label value (bounded cardinality): the pattern is.
  EXPECT_NE(text.find(R"(route="/api/v1/alarms/{id}",status="404")"), std::string::npos);
  EXPECT_EQ(text.find("12345"), std::string::npos);
}

}  // namespace
}  // namespace patrol::api
