#include "core/registration/registration.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_map>

namespace patrol {

std::string_view to_string(RegistrationFailure reason) {
  switch (reason) {
    case RegistrationFailure::kNone:
      return "trusted";
    case RegistrationFailure::kNoReference:
      return "no_reference";
    case RegistrationFailure::kTooFewMatches:
      return "too_few_matches";
    case RegistrationFailure::kTooFewCorrespondences:
      return "too_few_correspondences";
    case RegistrationFailure::kNoConsensus:
      return "no_consensus";
    case RegistrationFailure::kTooFewInliers:
      return "too_few_inliers";
    case RegistrationFailure::kLowInlierFraction:
      return "low_inlier_fraction";
    case RegistrationFailure::kHighResidual:
      return "high_residual";
    case RegistrationFailure::kUncertainPose:
      return "uncertain_pose";
    case RegistrationFailure::kDegenerateGeometry:
      return "degenerate_geometry";
    case RegistrationFailure::kLowOverlap:
      return "low_overlap";
  }
  return "unknown";
}

namespace {

std::int64_t voxel_key(int x, int y, int z) {
  // 21 bits per axis: +-1e6 voxels, far beyond any scan at centimetre voxels.
  const auto u = [](int v) { return static_cast<std::int64_t>(v + (1 << 20)) & 0x1FFFFF; };
  return (u(x) << 42) | (u(y) << 21) | u(z);
}

void fail(RegistrationResult& r, RegistrationFailure why, const std::string& text) {
  r.trusted = false;
  r.reason = why;
  r.explanation = text;
}

}  // namespace

double cloud_overlap(const PointCloud& current, const PointCloud& reference,
                     const Transform& T_ref_current, double distance_m, std::size_t max_points) {
  if (current.empty() || reference.empty() || max_points == 0) return 0.0;
  const double inv = 1.0 / distance_m;
  const auto cell = [&](double v) { return static_cast<int>(std::floor(v * inv)); };
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> grid;
  grid.reserve(reference.size() / 4 + 1);
  for (std::size_t i = 0; i < reference.size(); ++i) {
    const Eigen::Vector3f& p = reference.positions[i];
    grid[voxel_key(cell(p.x()), cell(p.y()), cell(p.z()))].push_back(static_cast<std::uint32_t>(i));
  }
  const std::size_t stride = std::max<std::size_t>(1, current.size() / max_points);
  const double d2 = distance_m * distance_m;
  std::size_t tested = 0, near = 0;
  for (std::size_t i = 0; i < current.size(); i += stride) {
    ++tested;
    const Eigen::Vector3d q = T_ref_current * current.positions[i].cast<double>();
    const int cx = cell(q.x()), cy = cell(q.y()), cz = cell(q.z());
    bool found = false;
    for (int dz = -1; dz <= 1 && !found; ++dz) {
      for (int dy = -1; dy <= 1 && !found; ++dy) {
        for (int dx = -1; dx <= 1 && !found; ++dx) {
          const auto it = grid.find(voxel_key(cx + dx, cy + dy, cz + dz));
          if (it == grid.end()) continue;
          for (const std::uint32_t j : it->second) {
            if ((reference.positions[j].cast<double>() - q).squaredNorm() <= d2) {
              found = true;
              break;
            }
          }
        }
      }
    }
    if (found) ++near;
  }
  return static_cast<double>(near) / static_cast<double>(tested);
}

namespace {

/// register_pair from the Sec. III-A matches of `current` (query) with `reference` (train).
RegistrationResult register_matched(const ScanFeatures& current, const PointCloud& current_points,
                                    const ReferenceScan& reference,
                                    const std::vector<FeatureMatch>& matches,
                                    const RegistrationParams& params,
                                    const std::optional<Transform>& prior_T_ref_current) {
  RegistrationResult r;
  r.reference_id = reference.features.scan_id;
  RegistrationEvidence& e = r.evidence;
  const ScanFeatures& ref = reference.features;
  e.matches = matches.size();
  e.similarity = similarity(matches.size(), current.size(), ref.size());

  // Sec. III-C: only matches whose keypoints both have a 3D position give correspondences.
  std::vector<Eigen::Vector3d> src, dst;  // current frame, reference frame
  for (const auto& m : matches) {
    const auto q = static_cast<std::size_t>(m.query);
    const auto t = static_cast<std::size_t>(m.train);
    if (current.has_position[q] == 0 || ref.has_position[t] == 0) continue;
    src.push_back(current.positions[q].cast<double>());
    dst.push_back(ref.positions[t].cast<double>());
  }
  e.correspondences = src.size();
  std::ostringstream why;
  if (e.matches < params.min_matches) {
    why << e.matches << " feature matches, " << params.min_matches << " needed";
    fail(r, RegistrationFailure::kTooFewMatches, why.str());
    return r;
  }
  if (e.correspondences < params.min_inliers) {
    why << e.correspondences << " matches with 3D on both sides, " << params.min_inliers
        << " needed";
    fail(r, RegistrationFailure::kTooFewCorrespondences, why.str());
    return r;
  }

  // Sec. III-D: trimmed SVD, after RANSAC unless the paper's plain variant is asked for.
  const Transform start = prior_T_ref_current.value_or(Transform::Identity());
  TrimmedSvdResult svd;
  if (params.estimator == PoseEstimator::kTrimmedSvd) {
    svd = trimmed_svd(src, dst, start, params.svd);
  } else {
    RansacParams rp = params.ransac;
    rp.inlier_threshold_m = params.inlier_threshold_m;
    const RansacResult rr = ransac_rigid(src, dst, rp);
    e.ransac_iterations = rr.iterations;
    if (!rr.T_dst_src) {
      fail(r, RegistrationFailure::kNoConsensus, "RANSAC found no consistent 3-point sample");
      return r;
    }
    std::vector<Eigen::Vector3d> is, id;
    for (const std::size_t i : rr.inliers) {
      is.push_back(src[i]);
      id.push_back(dst[i]);
    }
    svd = trimmed_svd(is, id, *rr.T_dst_src, params.svd);
    if (!svd.valid) svd.T_dst_src = *rr.T_dst_src;
    svd.valid = true;  // the RANSAC estimate stands when its inliers are too few to trim
  }
  e.svd_iterations = svd.iterations;
  e.svd_converged = svd.converged;
  r.T_ref_current = svd.T_dst_src;

  // Evidence under the final estimate, over all correspondences.
  std::vector<Eigen::Vector3d> inl;
  double sq = 0.0;
  const double t2 = params.inlier_threshold_m * params.inlier_threshold_m;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const double d2 = (dst[i] - r.T_ref_current * src[i]).squaredNorm();
    if (d2 <= t2) {
      inl.push_back(dst[i]);
      sq += d2;
    }
  }
  e.inliers = inl.size();
  e.inlier_rmse_m = inl.empty() ? 0.0 : std::sqrt(sq / static_cast<double>(inl.size()));
  if (inl.size() >= 2) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : inl) mean += p;
    mean /= static_cast<double>(inl.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : inl) cov += (p - mean) * (p - mean).transpose();
    cov /= static_cast<double>(inl.size());
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    e.inlier_spread_m = std::sqrt(std::max(0.0, es.eigenvalues()(1)));  // ascending order
    // First-order pose covariance: residual r_i = dt + dtheta x (q_i - mean), per-axis noise
    // rmse^2 / 3; information H = sum J_i^T J_i, covariance sigma^2 H^-1.
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    for (const auto& p : inl) {
      Eigen::Matrix<double, 3, 6> J;
      const Eigen::Vector3d d = p - mean;
      J.leftCols<3>().setIdentity();
      J.rightCols<3>() << 0, d.z(), -d.y(), -d.z(), 0, d.x(), d.y(), -d.x(), 0;
      H += J.transpose() * J;
    }
    const double sigma2 = std::max(e.inlier_rmse_m * e.inlier_rmse_m / 3.0, 1e-8);
    const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(H);
    if (lu.isInvertible()) {
      const Eigen::Matrix<double, 6, 6> pose_cov = sigma2 * lu.inverse();
      // The current origin o moves by dt + dtheta x (o - mean).
      const Eigen::Vector3d o = r.T_ref_current.translation() - mean;
      Eigen::Matrix<double, 3, 6> A;
      A.leftCols<3>().setIdentity();
      A.rightCols<3>() << 0, o.z(), -o.y(), -o.z(), 0, o.x(), o.y(), -o.x(), 0;
      e.translation_std_m = std::sqrt((A * pose_cov * A.transpose()).trace());
      e.rotation_std_deg = std::sqrt(pose_cov.bottomRightCorner<3, 3>().trace()) * 180.0 / M_PI;
    } else {
      e.translation_std_m = e.rotation_std_deg = std::numeric_limits<double>::infinity();
    }
  }
  e.overlap = cloud_overlap(current_points, reference.points, r.T_ref_current,
                            params.overlap_distance_m, params.overlap_max_points);

  const double fraction = static_cast<double>(e.inliers) / static_cast<double>(e.correspondences);
  if (!svd.valid) {
    fail(r, RegistrationFailure::kDegenerateGeometry, "correspondences are (nearly) collinear");
  } else if (e.inliers < params.min_inliers) {
    why << e.inliers << " inliers of " << e.correspondences << ", " << params.min_inliers
        << " needed";
    fail(r, RegistrationFailure::kTooFewInliers, why.str());
  } else if (fraction < params.min_inlier_fraction) {
    why << "inlier fraction " << fraction << " below " << params.min_inlier_fraction;
    fail(r, RegistrationFailure::kLowInlierFraction, why.str());
  } else if (e.inlier_rmse_m > params.max_inlier_rmse_m) {
    why << "inlier RMSE " << e.inlier_rmse_m << " m above " << params.max_inlier_rmse_m;
    fail(r, RegistrationFailure::kHighResidual, why.str());
  } else if (e.inlier_spread_m < params.min_inlier_spread_m) {
    why << "inliers spread " << e.inlier_spread_m << " m across, " << params.min_inlier_spread_m
        << " needed";
    fail(r, RegistrationFailure::kDegenerateGeometry, why.str());
  } else if (e.translation_std_m > params.max_translation_std_m ||
             e.rotation_std_deg > params.max_rotation_std_deg) {
    why << "predicted pose uncertainty " << e.translation_std_m << " m, " << e.rotation_std_deg
        << " deg (max " << params.max_translation_std_m << " m, " << params.max_rotation_std_deg
        << " deg)";
    fail(r, RegistrationFailure::kUncertainPose, why.str());
  } else if (e.overlap < params.min_overlap) {
    why << "overlap " << e.overlap << " below " << params.min_overlap;
    fail(r, RegistrationFailure::kLowOverlap, why.str());
  } else {
    r.trusted = true;
    r.reason = RegistrationFailure::kNone;
    why << e.inliers << "/" << e.correspondences << " inliers, RMSE " << e.inlier_rmse_m
        << " m, overlap " << e.overlap;
    r.explanation = why.str();
  }
  return r;
}

}  // namespace

RegistrationResult register_pair(const ScanFeatures& current, const PointCloud& current_points,
                                 const ReferenceScan& reference, const RegistrationParams& params,
                                 const std::optional<Transform>& prior_T_ref_current) {
  // Sec. III-A: matches between the pooled images of both scans, and Eq. 1.
  return register_matched(
      current, current_points, reference,
      match_features(current.descriptors, reference.features.descriptors, params.match), params,
      prior_T_ref_current);
}

RegistrationResult register_to_references(const ScanFeatures& current,
                                          const PointCloud& current_points,
                                          std::span<const ReferenceScan> references,
                                          const SimilarityIndex& index,
                                          const RegistrationParams& params) {
  if (references.empty() || index.scan_count() != references.size()) {
    RegistrationResult r;
    fail(r, RegistrationFailure::kNoReference,
         references.empty() ? "no reference scans" : "similarity index built over other scans");
    return r;
  }
  // Sec. III-B: the reference scan of highest similarity is S_r*.
  SimilarityRanking ranked = index.rank_with_matches(current.descriptors);
  if (ranked.candidates.empty()) {
    RegistrationResult r;
    fail(r, RegistrationFailure::kTooFewMatches, "the scan has no visual features");
    return r;
  }
  const std::size_t best = ranked.candidates.front().reference;
  // The filter's matches with S_r* are the registration's, unless it matched otherwise.
  if (!(index.params().match == params.match)) {
    ranked.best_matches =
        match_features(current.descriptors, references[best].features.descriptors, params.match);
  }
  RegistrationResult r = register_matched(current, current_points, references[best],
                                          ranked.best_matches, params, std::nullopt);
  r.reference = best;
  r.candidates = std::move(ranked.candidates);
  return r;
}

}  // namespace patrol
