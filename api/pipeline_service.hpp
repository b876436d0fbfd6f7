#pragma once

// The seam through which the teach / patrol / detection pipeline (issue 7's models,
// patrols and detections routes) plugs into the API. The daemon implements it
// (daemon/service/pipeline.hpp); operations that take time return a job id (or throw
// QueueFull), user errors are ApiErrors thrown here with the field they concern.

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "api/auth.hpp"
#include "storage/page.hpp"

namespace patrol::api {

/// A robot pose in the map frame, as a request may give the odometry of a stop (in
/// simulation the robot is driven there).
struct PoseInput {
  double x_m = 0.0;
  double y_m = 0.0;
  double yaw_rad = 0.0;
};

/// A route to drive: a route of the simulated scene by name, or poses.
struct RouteInput {
  std::optional<std::string> name;
  std::vector<PoseInput> poses;
};

class PipelineService {
 public:
  virtual ~PipelineService() = default;

  // Teach: POST/GET /models, GET/DELETE /models/{id}, POST /models/{id}/scans,
  // POST /models/{id}/build, POST /models/{id}/run (simulation), GET /models/{id}/cloud.
  virtual nlohmann::json create_model(const std::string& name, const nlohmann::json& params,
                                      const Principal& by) = 0;
  virtual storage::Page<nlohmann::json> list_models(int limit,
                                                    std::optional<std::int64_t> cursor) = 0;
  virtual std::optional<nlohmann::json> find_model(std::int64_t id) = 0;
  virtual bool delete_model(std::int64_t id, const Principal& by) = 0;
  /// Acquires one reference scan at the robot's current stop, or at `odometry` (a job id).
  virtual std::int64_t acquire_reference_scan(std::int64_t model_id,
                                              std::optional<PoseInput> odometry,
                                              const Principal& by) = 0;
  virtual std::int64_t build_model(std::int64_t model_id, const Principal& by) = 0;
  /// Simulation: drives `route`, acquiring a reference scan at each stop, then builds
  /// (one job).
  virtual std::int64_t teach_route(std::int64_t model_id, const RouteInput& route,
                                   const Principal& by) = 0;
  /// Binary little-endian PLY of the model's points, voxel-decimated to `voxel_m` (> 0),
  /// then evenly subsampled to at most `max_points` points.
  virtual std::optional<std::string> model_cloud_ply(std::int64_t model_id,
                                                     std::optional<double> voxel_m,
                                                     std::optional<std::size_t> max_points) = 0;
  /// GET /models/{id}/ndt: the model's Gaussians whose mean lies in `bbox` (model frame),
  /// at most `limit` of them (evenly subsampled when more match): {items, matched,
  /// truncated}. nullopt for an unknown model.
  virtual std::optional<nlohmann::json> model_ndt(std::int64_t model_id,
                                                  const Eigen::AlignedBox3d& bbox,
                                                  std::size_t limit) = 0;

  // Patrol: POST /patrols, GET /patrols, GET /patrols/{id}, POST /patrols/{id}/scans,
  // POST /patrols/{id}/finish, POST /patrols/{id}/run (simulation only).
  virtual nlohmann::json start_patrol(std::int64_t model_id, const Principal& by) = 0;
  /// Newest first; `state` "running", "finished" or "failed" (checked by the route).
  virtual storage::Page<nlohmann::json> list_patrols(int limit, std::optional<std::int64_t> cursor,
                                                     const std::optional<std::string>& state) = 0;
  virtual std::optional<nlohmann::json> find_patrol(std::int64_t id) = 0;
  virtual std::int64_t patrol_scan(std::int64_t patrol_id, std::optional<PoseInput> odometry,
                                   const Principal& by) = 0;
  virtual std::int64_t finish_patrol(std::int64_t patrol_id, const Principal& by) = 0;
  /// Drives `route` detecting at each stop, then (when `finish`) finishes the patrol.
  virtual std::int64_t run_patrol(std::int64_t patrol_id, const RouteInput& route, bool finish,
                                  const Principal& by) = 0;

  // Detections: GET /detections/{id}, /detections/{id}/cloud, /detections/{id}/regions;
  // alarm evidence: GET /alarms/{id}/evidence/{current|reference}.
  virtual std::optional<nlohmann::json> find_detection(std::int64_t id) = 0;
  virtual std::optional<std::string> detection_cloud_ply(std::int64_t id) = 0;
  virtual std::optional<nlohmann::json> detection_regions(std::int64_t id) = 0;
  virtual std::optional<std::string> alarm_evidence_png(std::int64_t alarm_id, bool reference) = 0;

  // Simulation: GET/PUT /sim/world (the variant in force), PUT /sim/faults.
  /// nullopt when the hardware is not simulated.
  virtual std::optional<nlohmann::json> sim_world() = 0;
  virtual nlohmann::json set_sim_variant(const std::string& variant, const Principal& by) = 0;
  /// `kind` nullopt: the device works again.
  virtual nlohmann::json set_sim_fault(const std::string& device,
                                       const std::optional<std::string>& kind,
                                       const Principal& by) = 0;

  /// What /status shows of the pipeline: hardware devices, the patrol in progress.
  virtual nlohmann::json status() = 0;
};

}  // namespace patrol::api
