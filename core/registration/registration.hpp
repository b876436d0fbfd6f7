#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"
#include "core/features/scan_features.hpp"
#include "core/registration/matching.hpp"
#include "core/registration/rigid_fit.hpp"
#include "core/registration/similarity_index.hpp"

namespace patrol {

/// How the pose is estimated from the 3D feature correspondences (Sec. III-D).
enum class PoseEstimator {
  kTrimmedSvd,            ///< the paper: trimmed SVD from the prior (identity if none)
  kRansacThenTrimmedSvd,  ///< RANSAC first, then the trimmed SVD on its inliers
};

/// Why a registration is not trusted (kNone: it is).
enum class RegistrationFailure {
  kNone,
  kNoReference,            ///< no reference scan to register against
  kTooFewMatches,          ///< fewer Sec. III-A matches than min_matches
  kTooFewCorrespondences,  ///< fewer than min_inliers matches with 3D on both sides
  kNoConsensus,            ///< RANSAC found no 3-point hypothesis
  kTooFewInliers,          ///< fewer consistent correspondences than min_inliers
  kLowInlierFraction,      ///< inliers / correspondences below min_inlier_fraction
  kHighResidual,           ///< inlier RMSE above max_inlier_rmse_m
  kDegenerateGeometry,     ///< inliers (nearly) on a line: rotation not determined
  kUncertainPose,          ///< the inliers' geometry and residual leave the pose uncertain
  kLowOverlap,             ///< aligned clouds overlap less than min_overlap
};
std::string_view to_string(RegistrationFailure reason);

struct RegistrationParams {
  MatchParams match;
  PoseEstimator estimator = PoseEstimator::kRansacThenTrimmedSvd;
  RansacParams ransac;
  TrimmedSvdParams svd;
  /// Evidence: a correspondence within this of its partner after alignment is an inlier.
  /// About 2-3 sigma of keypoint depth noise (laser ~1 cm, RGB-D ~1-3 cm at 2-3 m). Metres.
  double inlier_threshold_m = 0.05;
  // Verdict thresholds: every one must hold for the result to be trusted.
  std::size_t min_matches = 15;      ///< Sec. III-A matches
  std::size_t min_inliers = 12;      ///< inlier correspondences
  double min_inlier_fraction = 0.2;  ///< inliers / correspondences with 3D
  double max_inlier_rmse_m = 0.04;   ///< RMSE of the inliers, metres
  double min_inlier_spread_m = 0.1;  ///< 2nd principal std of the inliers, metres
  /// Predicted 1-sigma pose uncertainty (from the inliers' positions and RMSE, first-order
  /// least squares) above which the pose is not trusted: a few inliers on a small, far
  /// patch fit well yet leave rotation and translation coupled and loose. 3 sigma of these
  /// is about the 10 cm / 1.5 deg the issue allows at worst.
  double max_translation_std_m = 0.03;  ///< at the current scan's origin, metres
  double max_rotation_std_deg = 0.5;    ///< degrees
  /// Overlap: fraction of the current scan's points that, aligned, lie within
  /// overlap_distance_m of a reference point (a check by the whole clouds, which the
  /// features alone do not give).
  double overlap_distance_m = 0.05;
  double min_overlap = 0.2;
  std::size_t overlap_max_points = 4000;  ///< current points sampled for the overlap
};

/// What a registration rests on.
struct RegistrationEvidence {
  double similarity = 0.0;          ///< Eq. 1 with the reference scan
  std::size_t matches = 0;          ///< Sec. III-A matches
  std::size_t correspondences = 0;  ///< matches with a 3D position on both sides
  std::size_t inliers = 0;          ///< correspondences within inlier_threshold_m
  double inlier_rmse_m = 0.0;       ///< RMSE of the inliers under the result
  double inlier_spread_m = 0.0;     ///< 2nd principal standard deviation of the inliers
  double translation_std_m = 0.0;   ///< predicted 1-sigma error of the current origin, m
  double rotation_std_deg = 0.0;    ///< predicted 1-sigma rotation error, degrees
  double overlap = 0.0;             ///< see RegistrationParams::overlap_distance_m
  int ransac_iterations = 0;
  int svd_iterations = 0;
  bool svd_converged = false;
};

struct RegistrationResult {
  std::optional<std::size_t> reference;  ///< index of the reference scan registered to
  std::string reference_id;
  Transform T_ref_current = Transform::Identity();  ///< current robot frame -> reference's
  bool trusted = false;
  RegistrationFailure reason = RegistrationFailure::kNoReference;
  std::string explanation;  ///< the verdict in words, with the numbers behind it
  RegistrationEvidence evidence;
  std::vector<ScanCandidate> candidates;  ///< similarity filter ranking (model registration)
};

/// A reference scan as the registration needs it: its features and its points (robot
/// frame of that scan).
struct ReferenceScan {
  ScanFeatures features;
  PointCloud points;
};

/// Pairwise registration (Sec. III-A, C, D): T_ref_current from the features of both scans
/// and its evidence and verdict. `prior_T_ref_current` (odometry, when building the model
/// from a tour) is the start of the trimmed SVD; without it the start is the identity
/// (kTrimmedSvd) or the RANSAC estimate.
RegistrationResult register_pair(const ScanFeatures& current, const PointCloud& current_points,
                                 const ReferenceScan& reference,
                                 const RegistrationParams& params = {},
                                 const std::optional<Transform>& prior_T_ref_current = {});

/// Registration without a pose estimate against a set of reference scans (Sec. III-B):
/// the similarity filter (via `index`, built over `references` in order) chooses S_r*,
/// then register_pair against it.
RegistrationResult register_to_references(const ScanFeatures& current,
                                          const PointCloud& current_points,
                                          std::span<const ReferenceScan> references,
                                          const SimilarityIndex& index,
                                          const RegistrationParams& params = {});

/// The overlap of RegistrationParams: fraction of (up to max_points, evenly strided)
/// points of `current` within `distance_m` of some point of `reference` after T_ref_current.
double cloud_overlap(const PointCloud& current, const PointCloud& reference,
                     const Transform& T_ref_current, double distance_m, std::size_t max_points);

}  // namespace patrol
