#pragma once

// Alarms as patrold lists them (GET /api/v1/alarms items), against a simulated scene's
// ground truth, the way the end-to-end tests score a patrol: an alarm is at a change when
// its centroid, taken from the model frame to the world by the teach job's T_world_model,
// lies in one of the change's regions (the object's old or new place, or its appearance)
// grown by `margin_m` on every side.

#include <Eigen/Geometry>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hardware/sim/ground_truth.hpp"

namespace patrol::testing {

/// The clustering cell (0.1 m) plus 0.15 m of registration error and model drift (the
/// model's first-to-last drift is a few centimetres): the margin the tests grow regions by.
constexpr double kAlarmAtChangeMarginM = 0.25;

struct AlarmAtChange {
  std::int64_t id = 0;
  std::string kind;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  ///< centroid, world frame, metres
  std::vector<std::string> changes;                 ///< ids of the changes it lies in; none: false
};

inline std::vector<AlarmAtChange> alarms_at_changes(
    const nlohmann::json& alarms, const Eigen::Isometry3d& T_world_model,
    const std::vector<sim::GroundTruthChange>& changes, double margin_m = kAlarmAtChangeMarginM) {
  std::vector<AlarmAtChange> out;
  for (const auto& a : alarms) {
    AlarmAtChange m;
    m.id = a.at("id").get<std::int64_t>();
    m.kind = a.at("kind").get<std::string>();
    const auto& c = a.at("centroid");
    m.world = T_world_model *
              Eigen::Vector3d(c.at(0).get<double>(), c.at(1).get<double>(), c.at(2).get<double>());
    for (const auto& change : changes) {
      for (const auto& r : change.regions) {
        if (r.box.contains(m.world, margin_m)) {
          m.changes.push_back(change.id);
          break;
        }
      }
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace patrol::testing
