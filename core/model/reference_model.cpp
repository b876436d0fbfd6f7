#include "core/model/reference_model.hpp"

#include <algorithm>
#include <stdexcept>

namespace patrol {
namespace {

std::vector<cv::Mat> descriptor_blocks(const std::vector<ReferenceScan>& scans) {
  std::vector<cv::Mat> d;
  d.reserve(scans.size());
  for (const ReferenceScan& s : scans) d.push_back(s.features.descriptors);
  return d;
}

}  // namespace

ReferenceModel::ReferenceModel(ModelSettings settings, std::vector<ModelScanInfo> info,
                               std::vector<ReferenceScan> scans, ColourNdt ndt)
    : settings_(settings),
      info_(std::move(info)),
      scans_(std::move(scans)),
      ndt_(std::move(ndt)),
      index_(descriptor_blocks(scans_), settings_.similarity) {
  if (info_.size() != scans_.size()) {
    throw std::invalid_argument("reference model: " + std::to_string(info_.size()) +
                                " scan records but " + std::to_string(scans_.size()) +
                                " scans of features");
  }
}

ModelRegistration register_to_model(const ScanFeatures& current, const PointCloud& current_points,
                                    const ReferenceModel& model, const RegistrationParams& params) {
  ModelRegistration out;
  out.registration =
      register_to_references(current, current_points, model.scans(), model.index(), params);
  if (out.registration.reference) {
    out.T_model_robot =
        model.info(*out.registration.reference).T_model_robot * out.registration.T_ref_current;
  }
  return out;
}

std::optional<RegistrationErrors> registration_errors(
    const ReferenceModel& model, const ModelRegistration& result,
    const std::optional<Transform>& T_world_true) {
  if (!T_world_true || !result.registration.reference) return std::nullopt;
  const ModelScanInfo& ref = model.info(*result.registration.reference);
  if (!ref.T_world_robot_true) return std::nullopt;
  RegistrationErrors e;
  e.relative = pose_error(result.registration.T_ref_current,
                          ref.T_world_robot_true->inverse() * *T_world_true);
  const ModelScanInfo& first = model.info(0);
  if (first.T_world_robot_true) {
    const Transform T_world_model = *first.T_world_robot_true * first.T_model_robot.inverse();
    e.in_model = pose_error(T_world_model * result.T_model_robot, *T_world_true);
  }
  return e;
}

TourDrift tour_drift(std::span<const ModelScanInfo> info) {
  TourDrift d;
  if (info.empty()) return d;
  const ModelScanInfo& first = info.front();
  for (const ModelScanInfo& s : info) {
    if (!first.T_world_robot_true || !s.T_world_robot_true) {
      d.per_scan.emplace_back();
      continue;
    }
    const PoseError e = pose_error(first.T_model_robot.inverse() * s.T_model_robot,
                                   first.T_world_robot_true->inverse() * *s.T_world_robot_true);
    d.per_scan.push_back(e);
    d.worst.translation_m = std::max(d.worst.translation_m, e.translation_m);
    d.worst.rotation_deg = std::max(d.worst.rotation_deg, e.rotation_deg);
  }
  d.first_to_last = d.per_scan.back();
  return d;
}

}  // namespace patrol
