#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "core/cloud/transform.hpp"

namespace patrol {

/// The rigid transform T_dst_src minimising sum |dst_i - T src_i|^2 (Arun, Huang, Blostein
/// 1987, SVD of the cross-covariance), with the reflection case handled (Umeyama's sign
/// correction: a proper rotation always, also for coplanar points). nullopt for fewer than
/// 3 pairs or points that are (nearly) collinear, where the rotation is not determined.
std::optional<Transform> fit_rigid(std::span<const Eigen::Vector3d> src,
                                   std::span<const Eigen::Vector3d> dst);

struct TrimmedSvdParams {
  /// Sec. III-D: fraction of the correspondences, closest under the current estimate,
  /// that each iteration fits.
  double keep_fraction = 0.7;
  /// Sec. III-D: stop when the MSE of the kept pairs changes by less than this. m^2.
  double mse_change_tol_m2 = 1e-6;
  int max_iterations = 100;  ///< safety bound; the paper gives none
};

struct TrimmedSvdResult {
  Transform T_dst_src = Transform::Identity();
  double mse_m2 = 0.0;     ///< MSE of the kept pairs under T_dst_src, m^2
  int iterations = 0;      ///< SVD solutions computed
  bool converged = false;  ///< |dMSE| < tol reached before max_iterations
  bool valid = false;      ///< false: too few or degenerate pairs, T is the initial estimate
};

/// Sec. III-D, trimmed closed-form solution: from `initial`, repeatedly fit (fit_rigid) the
/// keep_fraction of pairs (src_i, dst_i) with the smallest distance |dst_i - T src_i|.
TrimmedSvdResult trimmed_svd(std::span<const Eigen::Vector3d> src,
                             std::span<const Eigen::Vector3d> dst, const Transform& initial,
                             const TrimmedSvdParams& params = {});

struct RansacParams {
  int max_iterations = 2000;         ///< 3-point samples drawn at most
  double inlier_threshold_m = 0.05;  ///< a pair within this under a hypothesis is an inlier
  double confidence = 0.999;         ///< stop once a better sample is this unlikely
  std::uint64_t seed = 1;            ///< the RNG seed: results are deterministic
  /// Samples whose triangle has its smallest height below this are degenerate. Metres.
  double min_sample_spread_m = 0.05;
};

struct RansacResult {
  std::optional<Transform> T_dst_src;  ///< refitted on the inliers; nullopt: no consensus
  std::vector<std::size_t> inliers;    ///< pair indices within the threshold
  int iterations = 0;
};

/// RANSAC over 3-point samples, the hypothesis with most inliers refitted on them.
RansacResult ransac_rigid(std::span<const Eigen::Vector3d> src,
                          std::span<const Eigen::Vector3d> dst, const RansacParams& params = {});

}  // namespace patrol
