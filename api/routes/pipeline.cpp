// The teach / patrol pipeline: /api/v1/models..., /api/v1/patrols..., /api/v1/detections...,
// alarm evidence images, and the simulated world (/api/v1/sim/...).
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

#include "api/json_input.hpp"
#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"

namespace patrol::api {
namespace {

using storage::Role;

constexpr std::size_t kMaxNameBytes = 200;
/// The most poses one route may have: a tour of a building, not an unbounded job.
constexpr std::size_t kMaxRoutePoses = 1000;
/// Coordinates beyond this are not a robot's pose on any premises, metres.
constexpr double kMaxCoordinateM = 1e5;

/// GET /models/{id}/cloud?max_points: a 3D view's worth, not a model's raw millions.
constexpr std::int64_t kMaxCloudPoints = 5'000'000;
/// GET /models/{id}/ndt?limit: the Gaussians of one region, each drawn as an ellipsoid.
constexpr std::int64_t kDefaultNdtGaussians = 500;
constexpr std::int64_t kMaxNdtGaussians = 5000;

/// ?bbox=minx,miny,minz,maxx,maxy,maxz (model frame, metres), required: six finite
/// numbers within +-1e5, each minimum at most its maximum.
Eigen::AlignedBox3d parse_bbox(const Target& target) {
  const auto it = target.query.find("bbox");
  const auto fail = [](const std::string& why) {
    return std::move(
        bad_request("query parameter 'bbox' must be minx,miny,minz,maxx,maxy,maxz in metres: " +
                    why)
            .with("parameter", "bbox"));
  };
  if (it == target.query.end()) throw fail("it is missing");
  std::array<double, 6> v{};
  const char* p = it->second.c_str();
  for (std::size_t k = 0; k < v.size(); ++k) {
    char* end = nullptr;
    v[k] = std::strtod(p, &end);
    if (end == p) throw fail("'" + it->second + "' does not have six numbers");
    if (!std::isfinite(v[k]) || std::abs(v[k]) > kMaxCoordinateM) {
      throw fail("each number must be finite and within +-1e5");
    }
    const char expected = k + 1 < v.size() ? ',' : '\0';
    if (*end != expected) throw fail("'" + it->second + "' is not six comma-separated numbers");
    p = end + 1;
  }
  const Eigen::Vector3d lo(v[0], v[1], v[2]);
  const Eigen::Vector3d hi(v[3], v[4], v[5]);
  if ((lo.array() > hi.array()).any()) throw fail("a minimum is above its maximum");
  return {lo, hi};
}

PipelineService& pipeline(RouteDeps& deps) {
  if (deps.pipeline == nullptr) {
    throw service_unavailable("the teach / patrol pipeline is not running in this daemon", 60);
  }
  return *deps.pipeline;
}

/// The body as an object, or an empty object when there is none.
nlohmann::json body_or_empty(const RouteContext& c) {
  if (c.request.body().empty()) return nlohmann::json::object();
  return parse_json_object(c.request, c.limits.max_json_depth);
}

double coordinate(const nlohmann::json& o, const std::string& key, const std::string& where,
                  bool required) {
  const auto it = o.find(key);
  if (it == o.end() || it->is_null()) {
    if (required) throw invalid_field(where + "." + key, "is required");
    return 0.0;
  }
  if (!it->is_number()) {
    throw invalid_field(where + "." + key, std::string("must be a number, not ") + it->type_name());
  }
  const double v = it->get<double>();
  if (!std::isfinite(v) || std::abs(v) > kMaxCoordinateM) {
    throw invalid_field(where + "." + key, "must be a finite number within +-1e5");
  }
  return v;
}

/// {"x_m": .., "y_m": .., "yaw_rad": ..} (yaw_deg instead of yaw_rad is accepted).
PoseInput parse_pose(const nlohmann::json& v, const std::string& where) {
  if (!v.is_object()) {
    throw invalid_field(where,
                        std::string("must be an object {x_m, y_m, yaw_rad}, not ") + v.type_name());
  }
  for (const auto& [key, value] : v.items()) {
    if (key != "x_m" && key != "y_m" && key != "yaw_rad" && key != "yaw_deg") {
      std::string field = where;
      field += ".";
      field += key;
      throw invalid_field(field, "is not a known field (x_m, y_m, yaw_rad, yaw_deg)");
    }
  }
  if (v.contains("yaw_rad") && v.contains("yaw_deg")) {
    throw invalid_field(where, "give yaw_rad or yaw_deg, not both");
  }
  PoseInput p;
  p.x_m = coordinate(v, "x_m", where, true);
  p.y_m = coordinate(v, "y_m", where, true);
  p.yaw_rad = v.contains("yaw_deg")
                  ? coordinate(v, "yaw_deg", where, true) * std::numbers::pi / 180.0
                  : coordinate(v, "yaw_rad", where, false);
  return p;
}

/// {"pose": {...}} or nothing: one stop.
std::optional<PoseInput> stop_pose(const RouteContext& c) {
  const nlohmann::json body = body_or_empty(c);
  JsonFields fields(body);
  const nlohmann::json* pose = fields.optional_member("pose");
  fields.reject_unknown();
  if (pose == nullptr) return std::nullopt;
  return parse_pose(*pose, "pose");
}

/// {"route": "name"} and/or {"poses": [...]}, plus what the caller reads from `fields`.
RouteInput parse_route(JsonFields& fields) {
  RouteInput route;
  route.name = fields.optional_string("route", kMaxNameBytes);
  if (const nlohmann::json* poses = fields.optional_member("poses")) {
    if (!poses->is_array()) {
      throw invalid_field("poses", std::string("must be an array, not ") + poses->type_name());
    }
    if (poses->size() > kMaxRoutePoses) {
      throw invalid_field("poses", "has more than " + std::to_string(kMaxRoutePoses) + " poses");
    }
    for (std::size_t i = 0; i < poses->size(); ++i) {
      route.poses.push_back(parse_pose((*poses)[i], "poses[" + std::to_string(i) + "]"));
    }
  }
  if (!route.name && route.poses.empty()) {
    throw invalid_field("route", "give a route of the scene by name (\"route\") or \"poses\"");
  }
  return route;
}

Response binary(const Request& req, std::string body, const std::string& type) {
  return text_response(req, http::status::ok, std::move(body), type);
}

}  // namespace

void add_pipeline_routes(Router& router, RouteDeps& deps) {
  // ------------------------------------------------------------ models
  router.add({http::verb::post, "/api/v1/models", Role::kOperator, [&deps](RouteContext& c) {
                const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
                JsonFields fields(body);
                const std::string name = fields.required_string("name", kMaxNameBytes);
                const nlohmann::json* params = fields.optional_member("params");
                fields.reject_unknown();
                if (name.empty()) throw invalid_field("name", "must not be empty");
                if (params != nullptr && !params->is_object()) {
                  throw invalid_field("params", "must be an object");
                }
                nlohmann::json model = pipeline(deps).create_model(
                    name, params ? *params : nlohmann::json::object(), c.principal);
                Response res = json_response(c.request, http::status::created, model);
                res.set(http::field::location,
                        "/api/v1/models/" + std::to_string(model["id"].get<std::int64_t>()));
                return res;
              }});

  router.add({http::verb::get, "/api/v1/models", Role::kViewer, [&deps](RouteContext& c) {
                const PageRequest page = page_request(c.target, c.limits);
                const auto models = pipeline(deps).list_models(page.limit, page.cursor);
                return json_response(c.request, http::status::ok,
                                     page_json(models, [](const nlohmann::json& m) { return m; }));
              }});

  router.add({http::verb::get, "/api/v1/models/{id}", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "model");
                const auto model = pipeline(deps).find_model(id);
                if (!model) throw not_found("model " + std::to_string(id));
                return json_response(c.request, http::status::ok, *model);
              }});

  router.add(
      {http::verb::delete_, "/api/v1/models/{id}", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "model");
         if (!pipeline(deps).delete_model(id, c.principal)) {
           throw not_found("model " + std::to_string(id));
         }
         deps.events_committed();
         Response res{http::status::no_content, c.request.version()};
         res.keep_alive(c.request.keep_alive());
         return res;
       }});

  router.add(
      {http::verb::post, "/api/v1/models/{id}/scans", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "model");
         const auto pose = stop_pose(c);
         const auto job = submit_job(
             [&] { return pipeline(deps).acquire_reference_scan(id, pose, c.principal); });
         return job_accepted(c.request, job);
       }});

  router.add(
      {http::verb::post, "/api/v1/models/{id}/build", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "model");
         const nlohmann::json body = body_or_empty(c);
         JsonFields(body).reject_unknown();
         const auto job = submit_job([&] { return pipeline(deps).build_model(id, c.principal); });
         return job_accepted(c.request, job);
       }});

  router.add(
      {http::verb::post, "/api/v1/models/{id}/run", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "model");
         const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
         JsonFields fields(body);
         const RouteInput route = parse_route(fields);
         fields.reject_unknown();
         const auto job =
             submit_job([&] { return pipeline(deps).teach_route(id, route, c.principal); });
         return job_accepted(c.request, job);
       }});

  router.add(
      {http::verb::get, "/api/v1/models/{id}/cloud", Role::kViewer, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "model");
         std::optional<double> voxel;
         if (const auto it = c.target.query.find("voxel_m"); it != c.target.query.end()) {
           char* end = nullptr;
           const double v = std::strtod(it->second.c_str(), &end);
           if (end == it->second.c_str() || *end != '\0' || !(v > 0.0) || v > 100.0) {
             throw std::move(bad_request("query parameter 'voxel_m' must be a number in (0, 100] "
                                         "metres, not '" +
                                         it->second + "'")
                                 .with("parameter", "voxel_m"));
           }
           voxel = v;
         }
         std::optional<std::size_t> max_points;
         if (const auto n = query_int(c.target, "max_points", 1, kMaxCloudPoints)) {
           max_points = static_cast<std::size_t>(*n);
         }
         auto ply = pipeline(deps).model_cloud_ply(id, voxel, max_points);
         if (!ply) throw not_found("model " + std::to_string(id));
         return binary(c.request, std::move(*ply), "application/vnd.ply");
       }});

  router.add({http::verb::get, "/api/v1/models/{id}/ndt", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "model");
                const Eigen::AlignedBox3d bbox = parse_bbox(c.target);
                const auto limit = query_int(c.target, "limit", 1, kMaxNdtGaussians);
                auto j = pipeline(deps).model_ndt(
                    id, bbox, static_cast<std::size_t>(limit.value_or(kDefaultNdtGaussians)));
                if (!j) throw not_found("model " + std::to_string(id));
                return json_response(c.request, http::status::ok, *j);
              }});

  // ------------------------------------------------------------ patrols
  router.add({http::verb::post, "/api/v1/patrols", Role::kOperator, [&deps](RouteContext& c) {
                const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
                JsonFields fields(body);
                const auto model_id =
                    fields.optional_int("model_id", 1, std::numeric_limits<std::int64_t>::max());
                fields.reject_unknown();
                if (!model_id) throw invalid_field("model_id", "is required");
                const nlohmann::json patrol = pipeline(deps).start_patrol(*model_id, c.principal);
                Response res = json_response(c.request, http::status::created, patrol);
                res.set(http::field::location,
                        "/api/v1/patrols/" + std::to_string(patrol["id"].get<std::int64_t>()));
                return res;
              }});

  router.add({http::verb::get, "/api/v1/patrols", Role::kViewer, [&deps](RouteContext& c) {
                const PageRequest page = page_request(c.target, c.limits);
                std::optional<std::string> state;
                if (const auto it = c.target.query.find("state"); it != c.target.query.end()) {
                  if (it->second != "running" && it->second != "finished" &&
                      it->second != "failed") {
                    throw std::move(bad_request("query parameter 'state' must be running, "
                                                "finished or failed, not '" +
                                                it->second + "'")
                                        .with("parameter", "state"));
                  }
                  state = it->second;
                }
                const auto patrols = pipeline(deps).list_patrols(page.limit, page.cursor, state);
                return json_response(c.request, http::status::ok,
                                     page_json(patrols, [](const nlohmann::json& p) { return p; }));
              }});

  router.add({http::verb::get, "/api/v1/patrols/{id}", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "patrol");
                const auto patrol = pipeline(deps).find_patrol(id);
                if (!patrol) throw not_found("patrol " + std::to_string(id));
                return json_response(c.request, http::status::ok, *patrol);
              }});

  router.add(
      {http::verb::post, "/api/v1/patrols/{id}/scans", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "patrol");
         const auto pose = stop_pose(c);
         const auto job =
             submit_job([&] { return pipeline(deps).patrol_scan(id, pose, c.principal); });
         return job_accepted(c.request, job);
       }});

  router.add(
      {http::verb::post, "/api/v1/patrols/{id}/finish", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "patrol");
         const nlohmann::json body = body_or_empty(c);
         JsonFields(body).reject_unknown();
         const auto job = submit_job([&] { return pipeline(deps).finish_patrol(id, c.principal); });
         return job_accepted(c.request, job);
       }});

  router.add(
      {http::verb::post, "/api/v1/patrols/{id}/run", Role::kOperator, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "patrol");
         const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
         JsonFields fields(body);
         const RouteInput route = parse_route(fields);
         const bool finish = fields.optional_bool("finish").value_or(true);
         fields.reject_unknown();
         const auto job =
             submit_job([&] { return pipeline(deps).run_patrol(id, route, finish, c.principal); });
         return job_accepted(c.request, job);
       }});

  // ------------------------------------------------------------ detections
  router.add({http::verb::get, "/api/v1/detections/{id}", Role::kViewer, [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "detection");
                const auto d = pipeline(deps).find_detection(id);
                if (!d) throw not_found("detection " + std::to_string(id));
                return json_response(c.request, http::status::ok, *d);
              }});

  router.add(
      {http::verb::get, "/api/v1/detections/{id}/cloud", Role::kViewer, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "detection");
         auto ply = pipeline(deps).detection_cloud_ply(id);
         if (!ply && !pipeline(deps).find_detection(id)) {
           throw not_found("detection " + std::to_string(id));
         }
         if (!ply) {
           throw ApiError(http::status::not_found, "not-found", "Not found",
                          "detection " + std::to_string(id) +
                              " has no difference cloud: none is made for a stop that was not "
                              "localised, and the retention policy (database.retention_days, "
                              "max_bytes, min_free_bytes) lets old ones go");
         }
         return binary(c.request, std::move(*ply), "application/vnd.ply");
       }});

  router.add(
      {http::verb::get, "/api/v1/detections/{id}/regions", Role::kViewer, [&deps](RouteContext& c) {
         const std::int64_t id = c.id("id", "detection");
         const auto regions = pipeline(deps).detection_regions(id);
         if (!regions) throw not_found("detection " + std::to_string(id));
         return json_response(c.request, http::status::ok, *regions);
       }});

  router.add({http::verb::get, "/api/v1/alarms/{id}/evidence/{which}", Role::kViewer,
              [&deps](RouteContext& c) {
                const std::int64_t id = c.id("id", "alarm");
                const std::string& which = c.params.at("which");
                if (which != "current" && which != "reference") {
                  throw not_found("evidence '" + which + "' (there is current and reference)");
                }
                auto image = pipeline(deps).alarm_evidence_png(id, which == "reference");
                if (!image)
                  throw not_found(which + " evidence image of alarm " + std::to_string(id));
                return binary(c.request, std::move(*image), "image/png");
              }});

  // ------------------------------------------------------------ simulation
  router.add({http::verb::get, "/api/v1/sim/world", Role::kViewer, [&deps](RouteContext& c) {
                const auto world = pipeline(deps).sim_world();
                if (!world) throw not_found("simulated world (hardware.mode is not sim)");
                return json_response(c.request, http::status::ok, *world);
              }});

  router.add({http::verb::put, "/api/v1/sim/world", Role::kOperator, [&deps](RouteContext& c) {
                const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
                JsonFields fields(body);
                const std::string variant = fields.required_string("variant", kMaxNameBytes);
                fields.reject_unknown();
                return json_response(c.request, http::status::ok,
                                     pipeline(deps).set_sim_variant(variant, c.principal));
              }});

  router.add({http::verb::put, "/api/v1/sim/faults", Role::kAdmin, [&deps](RouteContext& c) {
                const nlohmann::json body = parse_json_object(c.request, c.limits.max_json_depth);
                JsonFields fields(body);
                const std::string device = fields.required_string("device", kMaxNameBytes);
                const auto kind = fields.optional_string("kind", kMaxNameBytes);
                fields.reject_unknown();
                return json_response(c.request, http::status::ok,
                                     pipeline(deps).set_sim_fault(device, kind, c.principal));
              }});
}

}  // namespace patrol::api
