#include "core/registration/rigid_fit.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace patrol {

std::optional<Transform> fit_rigid(std::span<const Eigen::Vector3d> src,
                                   std::span<const Eigen::Vector3d> dst) {
  assert(src.size() == dst.size());
  if (src.size() < 3) return std::nullopt;
  const double n = static_cast<double>(src.size());
  Eigen::Vector3d cs = Eigen::Vector3d::Zero();
  Eigen::Vector3d cd = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) {
    cs += src[i];
    cd += dst[i];
  }
  cs /= n;
  cd /= n;
  // Arun et al.: H = sum (src_i - cs)(dst_i - cd)^T = U S V^T, R = V U^T.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < src.size(); ++i) H += (src[i] - cs) * (dst[i] - cd).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d& s = svd.singularValues();
  // Collinear (or coincident) points leave the rotation about their line undetermined.
  if (!(s(0) > 0.0) || s(1) <= 1e-9 * s(0)) return std::nullopt;
  // Reflection case (Arun Sec. IV, Umeyama 1991): when det(V U^T) = -1 the least-squares
  // orthogonal matrix is a reflection; flipping the axis of the smallest singular value
  // gives the best proper rotation (exact for coplanar points, where that value is 0).
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) D(2, 2) = -1.0;
  const Eigen::Matrix3d R = svd.matrixV() * D * svd.matrixU().transpose();
  Transform T = Transform::Identity();
  T.linear() = R;
  T.translation() = cd - R * cs;
  return T;
}

TrimmedSvdResult trimmed_svd(std::span<const Eigen::Vector3d> src,
                             std::span<const Eigen::Vector3d> dst, const Transform& initial,
                             const TrimmedSvdParams& params) {
  assert(src.size() == dst.size());
  assert(params.keep_fraction > 0.0 && params.keep_fraction <= 1.0);
  TrimmedSvdResult out;
  out.T_dst_src = initial;
  const std::size_t n = src.size();
  if (n < 3) return out;
  const std::size_t keep = std::clamp<std::size_t>(
      static_cast<std::size_t>(std::ceil(params.keep_fraction * static_cast<double>(n))), 3, n);
  std::vector<double> d2(n);
  std::vector<std::size_t> order(n);
  std::vector<Eigen::Vector3d> ks(keep), kd(keep);
  double prev_mse = std::numeric_limits<double>::infinity();
  for (int it = 0; it < params.max_iterations; ++it) {
    // Sec. III-D: the kept pairs depend on the current estimate, hence the iteration.
    for (std::size_t i = 0; i < n; ++i) d2[i] = (dst[i] - out.T_dst_src * src[i]).squaredNorm();
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::partial_sort(
        order.begin(), order.begin() + static_cast<std::ptrdiff_t>(keep), order.end(),
        [&](std::size_t a, std::size_t b) { return d2[a] < d2[b] || (d2[a] == d2[b] && a < b); });
    for (std::size_t k = 0; k < keep; ++k) {
      ks[k] = src[order[k]];
      kd[k] = dst[order[k]];
    }
    const std::optional<Transform> T = fit_rigid(ks, kd);
    if (!T) break;
    out.T_dst_src = *T;
    out.valid = true;
    out.iterations = it + 1;
    double mse = 0.0;
    for (std::size_t k = 0; k < keep; ++k) mse += (kd[k] - *T * ks[k]).squaredNorm();
    mse /= static_cast<double>(keep);
    out.mse_m2 = mse;
    if (std::abs(prev_mse - mse) < params.mse_change_tol_m2) {
      out.converged = true;
      break;
    }
    prev_mse = mse;
  }
  return out;
}

namespace {

/// Smallest height of the triangle abc: small when the three points are nearly collinear.
double smallest_height(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                       const Eigen::Vector3d& c) {
  const double twice_area = (b - a).cross(c - a).norm();
  const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
  return longest > 0.0 ? twice_area / longest : 0.0;
}

std::vector<std::size_t> inliers_of(const Transform& T, std::span<const Eigen::Vector3d> src,
                                    std::span<const Eigen::Vector3d> dst, double threshold) {
  std::vector<std::size_t> in;
  const double t2 = threshold * threshold;
  for (std::size_t i = 0; i < src.size(); ++i) {
    if ((dst[i] - T * src[i]).squaredNorm() <= t2) in.push_back(i);
  }
  return in;
}

}  // namespace

RansacResult ransac_rigid(std::span<const Eigen::Vector3d> src,
                          std::span<const Eigen::Vector3d> dst, const RansacParams& params) {
  assert(src.size() == dst.size());
  RansacResult out;
  const std::size_t n = src.size();
  if (n < 3) return out;
  std::mt19937_64 rng(params.seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  const double thr = params.inlier_threshold_m;
  std::optional<Transform> best;
  std::size_t best_count = 0;
  double needed = static_cast<double>(params.max_iterations);
  for (int it = 0; it < params.max_iterations && it < needed; ++it) {
    out.iterations = it + 1;
    const std::size_t a = pick(rng);
    std::size_t b = pick(rng);
    std::size_t c = pick(rng);
    if (a == b || b == c || a == c) continue;
    // A rigid motion keeps distances: reject samples that cannot all be right.
    const auto keeps = [&](std::size_t i, std::size_t j) {
      return std::abs((src[i] - src[j]).norm() - (dst[i] - dst[j]).norm()) <= 2.0 * thr;
    };
    if (!keeps(a, b) || !keeps(b, c) || !keeps(a, c)) continue;
    if (smallest_height(src[a], src[b], src[c]) < params.min_sample_spread_m) continue;
    const std::array<Eigen::Vector3d, 3> ss{src[a], src[b], src[c]};
    const std::array<Eigen::Vector3d, 3> dd{dst[a], dst[b], dst[c]};
    const std::optional<Transform> T = fit_rigid(ss, dd);
    if (!T) continue;
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if ((dst[i] - *T * src[i]).squaredNorm() <= thr * thr) ++count;
    }
    if (count > best_count) {
      best_count = count;
      best = T;
      // Iterations after which missing an all-inlier sample is 1 - confidence unlikely.
      const double w = static_cast<double>(count) / static_cast<double>(n);
      const double p_good = w * w * w;
      if (p_good >= 1.0) {
        needed = 0.0;
      } else if (p_good > 0.0) {
        needed = std::log(1.0 - params.confidence) / std::log(1.0 - p_good);
      }
    }
  }
  if (!best || best_count < 3) return out;
  std::vector<std::size_t> in = inliers_of(*best, src, dst, thr);
  // Refit on all inliers; keep the refit unless it loses support.
  std::vector<Eigen::Vector3d> is, id;
  for (const std::size_t i : in) {
    is.push_back(src[i]);
    id.push_back(dst[i]);
  }
  if (const std::optional<Transform> refit = fit_rigid(is, id)) {
    std::vector<std::size_t> in2 = inliers_of(*refit, src, dst, thr);
    if (in2.size() >= in.size()) {
      best = refit;
      in = std::move(in2);
    }
  }
  out.T_dst_src = best;
  out.inliers = std::move(in);
  return out;
}

}  // namespace patrol
