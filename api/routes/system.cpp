// GET /health, /api/v1/status, /api/v1/whoami, /metrics, /api/v1/openapi.json, websocket tickets,
// backups and the audit log.
#include <boost/beast/http/field.hpp>

#include "api/json_input.hpp"
#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"
#include "storage/audit_log.hpp"

namespace patrol::api {

using storage::Role;

Response job_accepted(const Request& req, std::int64_t job_id) {
  Response res =
      json_response(req, http::status::accepted,
                    {{"job_id", job_id}, {"job", "/api/v1/jobs/" + std::to_string(job_id)}});
  res.set(http::field::location, "/api/v1/jobs/" + std::to_string(job_id));
  return res;
}

void add_system_routes(Router& router, RouteDeps& deps) {
  // Liveness only: answering at all is the proof. Readiness is READY=1 to systemd.
  router.add({http::verb::get, "/health", std::nullopt, [](RouteContext& c) {
                return json_response(c.request, http::status::ok, {{"status", "ok"}});
              }});

  router.add({http::verb::get, "/api/v1/status", Role::kViewer, [&deps](RouteContext& c) {
                nlohmann::json status = deps.daemon.status();
                status["websocket_clients"] = deps.hub.size();
                return json_response(c.request, http::status::ok, status);
              }});

  // The dashboard enables what the role allows, rather than learn it from refusals.
  router.add({http::verb::get, "/api/v1/whoami", Role::kViewer, [](RouteContext& c) {
                return json_response(c.request, http::status::ok,
                                     {{"name", c.principal.name},
                                      {"role", storage::to_string(c.principal.role)},
                                      {"anonymous", c.principal.anonymous}});
              }});

  router.add({http::verb::get, "/metrics", Role::kViewer, [&deps](RouteContext& c) {
                return text_response(c.request, http::status::ok, deps.metrics.render(),
                                     "text/plain; version=0.0.4; charset=utf-8");
              }});

  router.add({http::verb::get, "/api/v1/openapi.json", std::nullopt, [](RouteContext& c) {
                return text_response(c.request, http::status::ok, openapi_document(),
                                     "application/json");
              }});

  // A plain GET on the event stream (no upgrade) is a client mistake worth explaining.
  router.add({http::verb::get, Router::kEventsPath, Role::kViewer, [](RouteContext&) -> Response {
                throw std::move(ApiError(http::status::upgrade_required, "upgrade-required",
                                         "Websocket required",
                                         "the event stream is a websocket: connect with "
                                         "Upgrade: websocket and ?ticket= from POST "
                                         "/api/v1/events/tickets")
                                    .with_header("Upgrade", "websocket"));
              }});

  router.add({http::verb::post, "/api/v1/events/tickets", Role::kViewer, [&deps](RouteContext& c) {
                const auto ticket = deps.tickets.issue(c.principal, TicketStore::Clock::now());
                if (!ticket) throw service_unavailable("too many unused websocket tickets", 5);
                return json_response(
                    c.request, http::status::created,
                    {{"ticket", *ticket},
                     {"expires_in_s", deps.tickets.ttl().count()},
                     {"url", std::string(Router::kEventsPath) + "?ticket=" + *ticket}});
              }});

  router.add({http::verb::post, "/api/v1/db/backup", Role::kAdmin, [&deps](RouteContext& c) {
                const auto id = submit_job([&] { return deps.daemon.backup(c.principal); });
                return job_accepted(c.request, id);
              }});

  router.add({http::verb::get, "/api/v1/audit", Role::kAdmin, [&deps](RouteContext& c) {
                const PageRequest page = page_request(c.target, c.limits);
                storage::AuditLog log(deps.db);
                auto entries = log.list(page.limit + 1, page.cursor);
                storage::Page<storage::AuditEntry> out;
                if (static_cast<int>(entries.size()) > page.limit) {
                  entries.pop_back();
                  out.next_cursor = entries.back().id;
                }
                out.items = std::move(entries);
                return json_response(
                    c.request, http::status::ok, page_json(out, [](const storage::AuditEntry& e) {
                      return nlohmann::json{{"id", e.id},         {"at", e.at},
                                            {"actor", e.actor},   {"action", e.action},
                                            {"target", e.target}, {"detail", e.detail}};
                    }));
              }});
}

void add_all_routes(Router& router, RouteDeps& deps) {
  add_system_routes(router, deps);
  add_alarm_routes(router, deps);
  add_webhook_routes(router, deps);
  add_job_routes(router, deps);
  add_pipeline_routes(router, deps);
  add_static_routes(router, deps);
}

}  // namespace patrol::api
