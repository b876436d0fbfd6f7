#include "core/model/model_builder.hpp"

#include <utility>

#include "core/cloud/voxel_filter.hpp"

namespace patrol {

ReferenceModelBuilder::ReferenceModelBuilder(ModelBuildParams params) : params_(params) {}

TourStep ReferenceModelBuilder::add(const Scan& scan) {
  return add(scan, extract_features(scan, params_.features));
}

TourStep ReferenceModelBuilder::add(const Scan& scan, ScanFeatures features) {
  validate_scan(scan);
  TourStep step;
  step.index = info_.size();
  step.keypoints = features.size();
  step.keypoints_with_position = features.count_with_position();

  ModelScanInfo& info = step.info;
  info.id = scan.id;
  info.sensor_origin = scan.sensor_origin;
  info.T_odom_robot = scan.T_odom_robot;
  info.T_world_robot_true = scan.T_world_robot_true;

  if (info_.empty()) {
    // The model frame is the odometry frame of the first stop.
    info.T_model_robot = scan.T_odom_robot;
    info.placement = TourPlacement::kFirst;
  } else {
    // Sec. III-B end: "each 3D scan is registered to the previous scan", the odometry step
    // giving the initial relative pose.
    const ModelScanInfo& prev = info_.back();
    const Transform odometry_step = prev.T_odom_robot.inverse() * scan.T_odom_robot;
    step.registration =
        register_pair(features, scan.points, scans_.back(), params_.registration, odometry_step);
    step.registration.reference = info_.size() - 1;
    info.registration_trusted = step.registration.trusted;
    info.registration_reason = step.registration.reason;
    info.registration = step.registration.evidence;
    info.odometry_disagreement = pose_error(step.registration.T_ref_current, odometry_step);
    const bool believable =
        info.odometry_disagreement.translation_m <= params_.max_odometry_disagreement_m &&
        info.odometry_disagreement.rotation_deg <= params_.max_odometry_disagreement_deg;
    Transform T_prev_robot = odometry_step;
    info.placement = TourPlacement::kOdometry;
    if (step.registration.trusted && believable) {
      T_prev_robot = step.registration.T_ref_current;
      info.placement = TourPlacement::kRegistered;
    }
    // Poses chained: no global optimisation (Sec. VI-C).
    info.T_model_robot = prev.T_model_robot * T_prev_robot;
  }

  // Sec. IV-B: the cloud in the model frame with illumination-normalised colours.
  const Eigen::Isometry3f T = info.T_model_robot.cast<float>();
  model_cloud_.reserve(model_cloud_.size() + scan.points.size());
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    const Eigen::Vector3f p = T * scan.points.positions[i];
    if (scan.points.is_coloured(i)) {
      model_cloud_.push_back(
          p, normalise_illumination(scan.points.colours[i], params_.illumination), true);
    } else {
      model_cloud_.push_back(p, Rgb{}, false);
    }
  }

  info_.push_back(info);
  scans_.push_back(
      {std::move(features), voxel_downsample(scan.points, params_.scan_cloud_voxel_m)});
  return step;
}

ReferenceModel ReferenceModelBuilder::finish(NdtBuildStats* stats) {
  NdtBuildResult ndt = build_colour_ndt(model_cloud_, params_.ndt);
  if (stats) *stats = ndt.stats;
  ModelSettings settings;
  settings.features = params_.features;
  settings.illumination = params_.illumination;
  settings.scan_cloud_voxel_m = params_.scan_cloud_voxel_m;
  settings.similarity = params_.similarity;
  ReferenceModel model(settings, std::move(info_), std::move(scans_), std::move(ndt.model));
  info_.clear();
  scans_.clear();
  model_cloud_ = PointCloud();
  return model;
}

}  // namespace patrol
