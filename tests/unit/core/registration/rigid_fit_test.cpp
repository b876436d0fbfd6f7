#include "core/registration/rigid_fit.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace patrol {
namespace {

Transform known_motion() {
  Transform T = Transform::Identity();
  T.linear() =
      (Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -0.5, 0.8).normalized())).toRotationMatrix();
  T.translation() = Eigen::Vector3d(2.5, -1.2, 0.7);
  return T;
}

double rotation_error_deg(const Transform& a, const Transform& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

struct Pairs {
  std::vector<Eigen::Vector3d> src, dst;
};

/// `n` points in a 6 x 4 x 3 m room, mapped by T with Gaussian noise `sigma`; exactly
/// round(outliers n) dst points, every few, replaced by random points (wrong matches).
Pairs make_pairs(const Transform& T, int n, double sigma, double outliers, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, 6.0), uy(0.0, 4.0), uz(0.0, 3.0);
  std::normal_distribution<double> noise(0.0, sigma);
  Pairs p;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d s(ux(rng), uy(rng), uz(rng));
    p.src.push_back(s);
    const bool wrong = std::floor((i + 1) * outliers) > std::floor(i * outliers);
    if (wrong) {
      p.dst.push_back(T * Eigen::Vector3d(ux(rng), uy(rng), uz(rng)));
    } else {
      p.dst.push_back(T * s + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    }
  }
  return p;
}

TEST(RigidFit, RecoversAKnownMotionExactlyFromCleanPairs) {
  const Transform T = known_motion();
  const Pairs p = make_pairs(T, 50, 0.0, 0.0, 1);
  const auto fit = fit_rigid(p.src, p.dst);
  ASSERT_TRUE(fit.has_value());
  EXPECT_LT((fit->matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-12);  // round-off only
  const TrimmedSvdResult t = trimmed_svd(p.src, p.dst, Transform::Identity());
  ASSERT_TRUE(t.valid);
  EXPECT_TRUE(t.converged);
  EXPECT_LT((t.T_dst_src.matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(RigidFit, CoplanarPointsGiveAProperRotationNotAReflection) {
  // Arun's reflection case: for coplanar points the smallest singular value is 0 and
  // V U^T may be a reflection; the fit must still return the true rotation.
  const Transform T = known_motion();
  std::vector<Eigen::Vector3d> src, dst;
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 4; ++j) {
      const Eigen::Vector3d s(0.5 * i, 0.7 * j + 0.1 * i * i, 0.0);  // all in z = 0
      src.push_back(s);
      dst.push_back(T * s);
    }
  }
  const auto fit = fit_rigid(src, dst);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->linear().determinant(), 1.0, 1e-12);
  EXPECT_LT((fit->matrix() - T.matrix()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(RigidFit, MirroredPointsStillGiveARotation) {
  // dst is a mirror image of src: the least-squares orthogonal matrix is a reflection,
  // which a rigid motion cannot be; the result must be a rotation (det +1).
  std::vector<Eigen::Vector3d> src, dst;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 30; ++i) {
    const Eigen::Vector3d s(u(rng), u(rng), u(rng));
    src.push_back(s);
    dst.emplace_back(s.x(), s.y(), -s.z());
  }
  const auto fit = fit_rigid(src, dst);
  ASSERT_TRUE(fit.has_value());
  EXPECT_NEAR(fit->linear().determinant(), 1.0, 1e-12);
  EXPECT_LT((fit->linear().transpose() * fit->linear() - Eigen::Matrix3d::Identity())
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
}

TEST(RigidFit, CollinearPointsAreRejected) {
  std::vector<Eigen::Vector3d> src, dst;
  for (int i = 0; i < 10; ++i) {
    src.emplace_back(0.1 * i, 0.2 * i, 0.3 * i);
    dst.push_back(known_motion() * src.back());
  }
  EXPECT_FALSE(fit_rigid(src, dst).has_value());
  EXPECT_FALSE(fit_rigid(std::span(src).first(2), std::span(dst).first(2)).has_value());
}

TEST(TrimmedSvd, ToleratesThirtyPercentOutliers) {
  // 1 cm noise; with 30% outliers the 70% kept pairs can be all inliers once the estimate
  // is close. Tolerances: 1 cm noise over ~200 inliers averages to a few mm.
  const Transform T = known_motion();
  const Pairs p = make_pairs(T, 300, 0.01, 0.3, 5);
  // Start from the identity as the paper does, but trimming from a pose 1.1 rad away
  // keeps outliers at first; the paper starts at identity because its scans are close.
  // We start near the pose (0.1 rad, 0.3 m off) to test the trimming itself.
  Transform start = T;
  start.linear() = T.linear() * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()).matrix();
  start.translation() += Eigen::Vector3d(0.3, 0.0, 0.0);
  const TrimmedSvdResult t = trimmed_svd(p.src, p.dst, start);
  ASSERT_TRUE(t.valid);
  EXPECT_TRUE(t.converged);
  // At the points' centroid (the origin is ~4 m away, where a 0.02 deg error alone moves
  // 1.4 mm) 1 cm noise over 210 inliers averages to ~1 mm; 5 mm and 0.1 deg allow 4 sigma.
  const Eigen::Vector3d c(3.0, 2.0, 1.5);
  EXPECT_LT((t.T_dst_src * c - T * c).norm(), 0.005);
  EXPECT_LT(rotation_error_deg(t.T_dst_src, T), 0.1);
  // Without trimming (keep all), the outliers pull the fit off by decimetres.
  TrimmedSvdParams all;
  all.keep_fraction = 1.0;
  const TrimmedSvdResult u = trimmed_svd(p.src, p.dst, start, all);
  EXPECT_GT((u.T_dst_src.translation() - T.translation()).norm(), 0.05);
}

TEST(Ransac, ThenTrimmedSvdToleratesSixtyPercentOutliersFromNoEstimate) {
  const Transform T = known_motion();
  const Pairs p = make_pairs(T, 300, 0.01, 0.6, 9);
  RansacParams rp;
  rp.seed = 42;
  const RansacResult r = ransac_rigid(p.src, p.dst, rp);
  ASSERT_TRUE(r.T_dst_src.has_value());
  // About 120 true pairs; a random pair lands within 5 cm of its partner by chance with
  // probability ~ (4/3 pi 0.05^3) / 72 m^3 ~ 1e-5, so the inlier count is ~120.
  EXPECT_GT(r.inliers.size(), 100U);
  EXPECT_LT(r.inliers.size(), 140U);
  std::vector<Eigen::Vector3d> is, id;
  for (const auto i : r.inliers) {
    is.push_back(p.src[i]);
    id.push_back(p.dst[i]);
  }
  const TrimmedSvdResult t = trimmed_svd(is, id, *r.T_dst_src);
  ASSERT_TRUE(t.valid);
  const Eigen::Vector3d c(3.0, 2.0, 1.5);  // 120 inliers, 70% kept: ~1.5 mm at the centroid
  EXPECT_LT((t.T_dst_src * c - T * c).norm(), 0.006);
  EXPECT_LT(rotation_error_deg(t.T_dst_src, T), 0.15);
  // The paper's trimmed SVD alone, from the identity, cannot get there.
  const TrimmedSvdResult plain = trimmed_svd(p.src, p.dst, Transform::Identity());
  EXPECT_GT((plain.T_dst_src.translation() - T.translation()).norm(), 0.1);
  // Deterministic: the same seed gives the same result.
  const RansacResult again = ransac_rigid(p.src, p.dst, rp);
  EXPECT_EQ(again.inliers, r.inliers);
  EXPECT_EQ(again.iterations, r.iterations);
}

}  // namespace
}  // namespace patrol
