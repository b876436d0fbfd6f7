// GET /api/v1/alarms, GET /api/v1/alarms/{id}, POST /api/v1/alarms/{id}/ack and /resolve.
#include "api/json_input.hpp"
#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"
#include "storage/alarm_repository.hpp"

namespace patrol::api {
namespace {

using storage::AlarmState;
using storage::Role;

/// The longest note an operator may attach, bytes.
constexpr std::size_t kMaxNoteBytes = 2000;

std::optional<AlarmState> state_filter(const Target& target) {
  const auto it = target.query.find("state");
  if (it == target.query.end()) return std::nullopt;
  for (const auto s : {AlarmState::kOpen, AlarmState::kAcknowledged, AlarmState::kResolved}) {
    if (it->second == storage::to_string(s)) return s;
  }
  throw std::move(bad_request("query parameter 'state' must be open, acknowledged or resolved, "
                              "not '" +
                              it->second + "'")
                      .with("parameter", "state"));
}

/// POST .../ack and .../resolve: {"note": "..."} (optional, at most kMaxNoteBytes).
Handler transition(RouteDeps& deps, bool acknowledge) {
  return [&deps, acknowledge](RouteContext& c) {
    const std::int64_t id = c.id("id", "alarm");
    std::string note;
    if (!c.request.body().empty()) {
      const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
      JsonFields fields(body);
      note = fields.optional_string("note", kMaxNoteBytes).value_or("");
      fields.reject_unknown();
    }
    storage::AlarmRepository alarms(deps.db);
    if (!alarms.find(id)) throw not_found("alarm " + std::to_string(id));
    const storage::Alarm updated = acknowledge
                                       ? alarms.acknowledge(id, c.principal.name, note, deps.now())
                                       : alarms.resolve(id, c.principal.name, note, deps.now());
    deps.events_committed();
    return json_response(c.request, http::status::ok, storage::to_json(updated));
  };
}

}  // namespace

void add_alarm_routes(Router& router, RouteDeps& deps) {
  router.add({http::verb::get, "/api/v1/alarms", Role::kViewer, [&deps](RouteContext& c) {
                const auto state = state_filter(c.target);
                const PageRequest page = page_request(c.target, c.limits);
                const auto alarms =
                    storage::AlarmRepository(deps.db).list(state, page.limit, page.cursor);
                return json_response(
                    c.request, http::status::ok,
                    page_json(alarms, [](const storage::Alarm& a) { return storage::to_json(a); }));
              }});

  router.add({http::verb::get, "/api/v1/alarms/{id}", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "alarm");
                const auto alarm = storage::AlarmRepository(deps.db).find(id);
                if (!alarm) throw not_found("alarm " + std::to_string(id));
                return json_response(c.request, http::status::ok, storage::to_json(*alarm));
              }});

  router.add(
      {http::verb::post, "/api/v1/alarms/{id}/ack", Role::kOperator, transition(deps, true)});
  router.add(
      {http::verb::post, "/api/v1/alarms/{id}/resolve", Role::kOperator, transition(deps, false)});
}

}  // namespace patrol::api
