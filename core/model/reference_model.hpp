#pragma once

// The reference model of a tour (paper Sec. III-B end, Sec. IV): the registered reference
// scans with their poses, visual features and sensor origins, and the Colour 3D-NDT of
// all their points. Built by ReferenceModelBuilder (model_builder.hpp), stored with
// serialise_model (model_serialisation.hpp), used by register_to_model.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/cloud/transform.hpp"
#include "core/colour/illumination.hpp"
#include "core/features/scan_features.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/registration/registration.hpp"
#include "core/registration/similarity_index.hpp"

namespace patrol {

/// How a reference scan got its pose in the model frame.
enum class TourPlacement : std::uint8_t {
  kFirst = 0,       ///< the first scan: its odometry pose defines the model frame
  kRegistered = 1,  ///< registered to the previous scan (Sec. III-B end), result trusted
  kOdometry = 2,    ///< registration not trusted (or contradicting odometry): odometry chained
};

/// What the model keeps of one reference scan besides its features and points.
struct ModelScanInfo {
  std::string id;
  /// The scan's robot frame in the model frame (registrations chained from the first).
  Transform T_model_robot = Transform::Identity();
  /// Where the range sensor's rays start, in the scan's robot frame (Scan::sensor_origin);
  /// the visibility reasoning casts rays from T_model_robot * sensor_origin.
  Eigen::Vector3d sensor_origin = Eigen::Vector3d::Zero();
  Transform T_odom_robot = Transform::Identity();  ///< odometry at the stop
  std::optional<Transform> T_world_robot_true;     ///< ground truth, where the dataset has it
  TourPlacement placement = TourPlacement::kFirst;
  /// The registration to the previous scan (kFirst: none, all zero).
  bool registration_trusted = false;
  RegistrationFailure registration_reason = RegistrationFailure::kNoReference;
  RegistrationEvidence registration;
  /// |registration - odometry| of the step from the previous scan: metres and degrees.
  PoseError odometry_disagreement;

  /// The sensor origin in the model frame.
  Eigen::Vector3d sensor_origin_model() const { return T_model_robot * sensor_origin; }
};

/// How the model was made, so that patrol scans are described in the same way.
struct ModelSettings {
  FeatureParams features;           ///< SIFT and keypoint depth of the reference scans
  IlluminationParams illumination;  ///< the colour normalisation of the NDT's colours
  /// Edge of the voxels each reference scan's kept cloud was reduced to, metres.
  double scan_cloud_voxel_m = 0.02;
  SimilarityIndexParams similarity;  ///< the similarity filter over the reference scans
};

/// The reference model. Immutable; const use is thread-safe.
class ReferenceModel {
 public:
  /// `info[k]` and `scans[k]` describe reference scan k (same count); `scans[k]`'s features
  /// and points are in its robot frame. Builds the similarity index over the scans'
  /// descriptors. Throws std::invalid_argument for mismatched sizes.
  ReferenceModel(ModelSettings settings, std::vector<ModelScanInfo> info,
                 std::vector<ReferenceScan> scans, ColourNdt ndt);

  std::size_t size() const { return info_.size(); }
  const ModelSettings& settings() const { return settings_; }
  std::span<const ModelScanInfo> info() const { return info_; }
  const ModelScanInfo& info(std::size_t k) const { return info_[k]; }
  /// The reference scans as the registration takes them (features, kept cloud).
  std::span<const ReferenceScan> scans() const { return scans_; }
  const ColourNdt& ndt() const { return ndt_; }
  /// Sec. III-B: the similarity filter's index over every reference descriptor.
  const SimilarityIndex& index() const { return index_; }

 private:
  ModelSettings settings_;
  std::vector<ModelScanInfo> info_;
  std::vector<ReferenceScan> scans_;
  ColourNdt ndt_;
  SimilarityIndex index_;
};

/// A patrol scan registered against the model without a pose estimate.
struct ModelRegistration {
  RegistrationResult registration;  ///< against the chosen reference scan, with its evidence
  /// The scan's robot frame in the model frame: T_model_ref * T_ref_current. Meaningful
  /// only when registration.trusted; an untrusted scan is "localisation failed".
  Transform T_model_robot = Transform::Identity();
};

/// Sec. III-B..D: the similarity filter picks the most similar reference scan S_r*, the
/// scan is registered to it (register_pair), and the pose is carried into the model frame.
ModelRegistration register_to_model(const ScanFeatures& current, const PointCloud& current_points,
                                    const ReferenceModel& model,
                                    const RegistrationParams& params = {});

/// Where the truth is known, how wrong a registration is.
struct RegistrationErrors {
  /// Of T_ref_current against the true relative pose of the current scan and the chosen
  /// reference scan: the registration's own error.
  PoseError relative;
  /// Of T_model_robot against the truth, with the model frame tied to the world by the
  /// first reference scan: the registration's error plus the model's drift at S_r*.
  std::optional<PoseError> in_model;
};

/// nullopt unless the current scan and the chosen reference scan have true poses.
std::optional<RegistrationErrors> registration_errors(const ReferenceModel& model,
                                                      const ModelRegistration& result,
                                                      const std::optional<Transform>& T_world_true);

/// The model's accumulated drift where its scans have true poses: scan k's pose relative
/// to the first, T_model_0^-1 T_model_k, against the true one (Sec. VI-C reports the
/// first-to-last error of the sequential registration as "a few centimeters").
struct TourDrift {
  std::vector<std::optional<PoseError>> per_scan;  ///< nullopt without truth
  std::optional<PoseError> first_to_last;
  PoseError worst;  ///< largest translation and largest rotation (possibly of two scans)
};
TourDrift tour_drift(std::span<const ModelScanInfo> info);

}  // namespace patrol
