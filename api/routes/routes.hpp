#pragma once

#include <filesystem>
#include <functional>
#include <optional>

#include "api/event_hub.hpp"
#include "api/metrics.hpp"
#include "api/pipeline_service.hpp"
#include "api/router.hpp"
#include "api/services.hpp"
#include "storage/database.hpp"

namespace patrol::api {

/// What the routes work with. Storage is used directly where a repository is the whole
/// story (alarms, webhooks, audit); the daemon's own machinery comes in as interfaces.
struct RouteDeps {
  storage::Database& db;
  JobService& jobs;
  DaemonService& daemon;
  Metrics& metrics;
  TicketStore& tickets;
  EventHub& hub;
  /// Called after a route committed events (an acknowledged alarm), so websocket
  /// clients and the webhook dispatcher look at the log now rather than at their next poll.
  std::function<void()> events_committed;
  std::function<double()> now;  ///< Unix time, seconds
  /// The dashboard's files, served under /ui/; nullopt serves none.
  std::optional<std::filesystem::path> web_root;
  /// The teach / patrol pipeline; null: its routes answer 503.
  PipelineService* pipeline = nullptr;
};

void add_system_routes(Router& router, RouteDeps& deps);
void add_alarm_routes(Router& router, RouteDeps& deps);
void add_webhook_routes(Router& router, RouteDeps& deps);
void add_job_routes(Router& router, RouteDeps& deps);
void add_static_routes(Router& router, RouteDeps& deps);
/// Models, patrols, detections, alarm evidence and the simulated world.
void add_pipeline_routes(Router& router, RouteDeps& deps);
/// Every route above, in one call.
void add_all_routes(Router& router, RouteDeps& deps);

/// The OpenAPI 3 document (api/openapi.json, embedded at build time).
const std::string& openapi_document();

}  // namespace patrol::api
