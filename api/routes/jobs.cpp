// GET /api/v1/jobs, GET /api/v1/jobs/{id}, DELETE /api/v1/jobs/{id} (cancel).
#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"

namespace patrol::api {
namespace {

using storage::Role;

std::optional<storage::JobState> state_filter(const Target& target) {
  const auto it = target.query.find("state");
  if (it == target.query.end()) return std::nullopt;
  const auto state = storage::parse_job_state(it->second);
  if (!state) {
    throw std::move(bad_request("query parameter 'state' must be queued, running, succeeded, "
                                "failed or cancelled, not '" +
                                it->second + "'")
                        .with("parameter", "state"));
  }
  return state;
}

}  // namespace

void add_job_routes(Router& router, RouteDeps& deps) {
  router.add({http::verb::get, "/api/v1/jobs", Role::kViewer, [&deps](RouteContext& c) {
                const auto state = state_filter(c.target);
                const PageRequest page = page_request(c.target, c.limits);
                const auto jobs = deps.jobs.list(state, page.limit, page.cursor);
                return json_response(
                    c.request, http::status::ok,
                    page_json(jobs, [](const storage::Job& j) { return storage::to_json(j); }));
              }});

  router.add({http::verb::get, "/api/v1/jobs/{id}", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "job");
                const auto job = deps.jobs.find(id);
                if (!job) throw not_found("job " + std::to_string(id));
                return json_response(c.request, http::status::ok, storage::to_json(*job));
              }});

  router.add({http::verb::delete_, "/api/v1/jobs/{id}", Role::kOperator, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "job");
                using Outcome = JobService::CancelOutcome;
                switch (deps.jobs.cancel(id, c.principal)) {
                  case Outcome::kNotFound:
                    throw not_found("job " + std::to_string(id));
                  case Outcome::kAlreadyFinished:
                    throw conflict("job " + std::to_string(id) + " has already finished");
                  case Outcome::kCancelled:
                  case Outcome::kRequested:
                    break;
                }
                const auto job = deps.jobs.find(id);
                return json_response(c.request, http::status::accepted,
                                     job ? storage::to_json(*job) : nlohmann::json::object());
              }});
}

}  // namespace patrol::api
