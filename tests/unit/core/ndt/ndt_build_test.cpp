#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <atomic>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/ndt/colour_ndt.hpp"
#include "tests/unit/core/ndt/ndt_test_scenes.hpp"

namespace patrol {
namespace {

using ndt_test::add_patch;
using ndt_test::solid;

constexpr Rgb kGrey{128, 128, 128};

// The eigenvector of the smallest eigenvalue: a planar Gaussian's normal.
Eigen::Vector3d normal_of(const Eigen::Matrix3f& cov) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov.cast<double>());
  return es.eigenvectors().col(0);
}

double smallest_sigma(const Eigen::Matrix3f& cov) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov.cast<double>());
  return std::sqrt(es.eigenvalues()[0]);
}

class BothCriteria : public ::testing::TestWithParam<SplitCriterion> {};
INSTANTIATE_TEST_SUITE_P(Ndt, BothCriteria,
                         ::testing::Values(SplitCriterion::kVariance,
                                           SplitCriterion::kStandardDeviation));

TEST_P(BothCriteria, NoisyPlaneRecoversMeanAndNormal) {
  // A tilted plane through the centre of one 0.5 m cell, 3 mm noise.
  std::mt19937 rng(1);
  PointCloud cloud;
  const Eigen::Vector3d centre(0.25, 0.25, 0.25);
  const Eigen::Vector3d a(0.44, 0.0, 0.044);   // slope 0.1 along x
  const Eigen::Vector3d b(0.0, 0.44, -0.022);  // slope -0.05 along y
  add_patch(cloud, rng, 2000, centre - 0.5 * a - 0.5 * b, a, b, 0.003, solid(kGrey));
  NdtParams params;
  params.split_criterion = GetParam();
  const NdtBuildResult r = build_colour_ndt(cloud, params);
  ASSERT_EQ(r.stats.gaussians, 1U);
  EXPECT_EQ(r.stats.spatial_splits, 0U);
  const NdtGaussian& g = r.model.gaussians()[0];
  EXPECT_EQ(g.point_count, 2000U);
  // In-plane the mean's standard error is 0.13 m / sqrt(2000) = 3 mm: 1 cm is 3 sigma.
  EXPECT_LT((g.mean.cast<double>() - centre).norm(), 0.01);
  // Normal: 3 mm noise over a 0.44 m patch of 2000 points tilts it by ~0.01 deg; 0.5 deg.
  const Eigen::Vector3d n_true = a.cross(b).normalized();
  EXPECT_GT(std::abs(normal_of(g.covariance).dot(n_true)), std::cos(0.5 * M_PI / 180.0));
  // The 3 mm thickness is below the 1 cm floor: regularised up to exactly the floor.
  EXPECT_NEAR(smallest_sigma(g.covariance), params.spatial_noise_sigma, 1e-5);
}

// An L-shaped corner: two perpendicular 2 mm-noise walls meeting in one cell.
PointCloud corner(double size) {
  std::mt19937 rng(2);
  PointCloud cloud;
  const double s = 0.96 * size;
  const Eigen::Vector3d o = Eigen::Vector3d::Constant(0.02 * size);
  add_patch(cloud, rng, 1500, o, {0, s, 0}, {0, 0, s}, 0.002, solid(kGrey));  // x = const
  add_patch(cloud, rng, 1500, o, {s, 0, 0}, {0, 0, s}, 0.002, solid(kGrey));  // y = const
  return cloud;
}

TEST_P(BothCriteria, CornerInOneCellSplitsIntoTwoPlanes) {
  // As deviations the criterion acts at 0.5 m (the corner's product is ~0.003 m^3); as
  // variances only from ~1.2 m cells (the product scales with size^6), so it gets 2 m.
  NdtParams params;
  params.split_criterion = GetParam();
  params.cell_size = GetParam() == SplitCriterion::kVariance ? 2.0 : 0.5;
  const NdtBuildResult r = build_colour_ndt(corner(params.cell_size), params);
  EXPECT_EQ(r.stats.model_cells, 1U);
  EXPECT_EQ(r.stats.spatial_splits, 1U);
  ASSERT_EQ(r.model.gaussians().size(), 2U);
  bool seen_x = false;
  bool seen_y = false;
  for (const NdtGaussian& g : r.model.gaussians()) {
    // Near-planar: the thin axis is at the noise floor (2 mm noise < 1 cm floor; the
    // ratio cap allows at most sigma_max / 31.6, which is below the floor at 0.5 m and
    // 1.8 cm at 2 m); 2 cm bounds both.
    EXPECT_LT(smallest_sigma(g.covariance), 0.02);
    const Eigen::Vector3d n = normal_of(g.covariance);
    // A Eq. 5 split puts every point of each wall on its own side: the normals are the
    // axes within the tilt noise makes (< 1 deg).
    seen_x = seen_x || std::abs(n.x()) > 0.9998;
    seen_y = seen_y || std::abs(n.y()) > 0.9998;
    // Points within the 2 mm noise of the corner line can land on either side: ~6 of 1500.
    EXPECT_NEAR(static_cast<double>(g.point_count), 1500.0, 20.0);
  }
  EXPECT_TRUE(seen_x && seen_y);
}

TEST(NdtBuild, VarianceCriterionDoesNotSplitTheCornerAtHalfAMetre) {
  // The ambiguity made concrete (docs/ndt.md): the same corner at 0.5 m has a variance
  // product ~1e-5 m^6, two orders below 0.001.
  NdtParams params;
  params.split_criterion = SplitCriterion::kVariance;
  const NdtBuildResult r = build_colour_ndt(corner(0.5), params);
  EXPECT_EQ(r.stats.spatial_splits, 0U);
  EXPECT_EQ(r.model.gaussians().size(), 1U);
}

TEST_P(BothCriteria, TwoColouredFloorSplitsInColour) {
  // 5 cm red and blue stripes on a floor, camera noise 2 RGB units: colour deviation
  // ~60 units along red-blue, far above 10 as a variance or a deviation; each colour alone
  // (2 units, variance 4) is below both.
  std::mt19937 rng(3);
  PointCloud cloud;
  const Rgb red{200, 60, 60};
  const Rgb blue{60, 60, 200};
  const auto stripes = [&](double u, double) { return static_cast<int>(u * 10) % 2 ? red : blue; };
  add_patch(cloud, rng, 3000, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002, stripes, 2.0);
  NdtParams params;
  params.colour_split_criterion = GetParam();
  const NdtBuildResult r = build_colour_ndt(cloud, params);
  EXPECT_EQ(r.stats.spatial_splits, 0U);
  EXPECT_EQ(r.stats.colour_splits, 1U);
  ASSERT_EQ(r.model.gaussians().size(), 2U);
  for (const NdtGaussian& g : r.model.gaussians()) {
    ASSERT_TRUE(g.has_colour());
    const bool is_red = g.colour_mean.x() > g.colour_mean.z();
    const Eigen::Vector3f expected =
        is_red ? Eigen::Vector3f(200, 60, 60) : Eigen::Vector3f(60, 60, 200);
    // 1500 points of 2-unit noise: the mean is within 0.1 unit; 1 unit allows rounding.
    EXPECT_LT((g.colour_mean - expected).norm(), 1.0F);
    // Both halves still span the whole cell: the same plane.
    EXPECT_GT(std::abs(normal_of(g.covariance).z()), 0.9998);
  }
  // Spatial scores of new floor points stay low and colour scores follow the stripe.
  PointCloud probe;
  add_patch(probe, rng, 500, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.0, stripes, 0.0);
  const NdtScores s = r.model.query(probe);
  for (std::size_t i = 0; i < probe.size(); ++i) {
    ASSERT_EQ(s.spatial_status[i], ScoreStatus::kScored);
    ASSERT_EQ(s.colour_status[i], ScoreStatus::kScored);
    // On the plane and inside the patch: 0 up to the float rounding of d^2 (~1e-6).
    EXPECT_LT(s.spatial[i], 0.01F);
    // Exact stripe colours, 0.1 unit from the means, well inside the noise floor.
    EXPECT_LT(s.colour[i], 0.01F);
  }
}

TEST(NdtBuild, VarianceColourCriterionFragmentsOrdinaryCameraNoise) {
  // Camera noise of 4 RGB units (variance 16 > 10) on uniform paint: as a variance the
  // paper's threshold splits noise until the sides run out of points or depth; as a
  // deviation (4 < 10) it does not split at all.
  std::mt19937 rng(4);
  PointCloud cloud;
  add_patch(cloud, rng, 2000, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002,
            solid(Rgb{150, 100, 80}), 4.0);
  NdtParams params;
  params.colour_split_criterion = SplitCriterion::kStandardDeviation;
  EXPECT_EQ(build_colour_ndt(cloud, params).stats.colour_splits, 0U);
  params.colour_split_criterion = SplitCriterion::kVariance;
  const NdtBuildStats st = build_colour_ndt(cloud, params).stats;
  EXPECT_GE(st.colour_splits, 7U);  // at least three levels of the binary tree
}

TEST(NdtBuild, SmallGroupOfColoursGetsAGaussianOfItsOwn) {
  // A white poster with a small print, 1.6% of the returns and 70 RGB units from the
  // white (store_lab's orange shape): the colour deviation of the whole cell is
  // sqrt(0.016 * 70^2 + noise) ~ 9.3 < 10, so the paper's criterion keeps one Gaussian,
  // whose colour support ends ~45 units from its mean and leaves the print unexplained.
  const Rgb white{200, 200, 200};
  const Rgb print{200, 160, 143};  // 69.6 units from the white
  const auto poster = [&](double u, double v) { return u < 0.126 && v < 0.126 ? print : white; };
  std::mt19937 rng(11);
  PointCloud cloud;
  add_patch(cloud, rng, 4000, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002, poster, 3.0);
  const NdtBuildResult r = build_colour_ndt(cloud, NdtParams{});
  ASSERT_EQ(r.model.gaussians().size(), 1U + r.stats.colour_splits);
  EXPECT_GE(r.stats.colour_splits, 1U);
  EXPECT_EQ(r.stats.spatial_splits, 0U);
  bool print_held = false;
  for (const NdtGaussian& g : r.model.gaussians()) {
    print_held |= (g.colour_mean - Eigen::Vector3f(200, 160, 143)).norm() < 3.0F;
  }
  EXPECT_TRUE(print_held);

  // A second sampling of the same poster is explained everywhere; a colour neither had,
  // as far from the white as the print, is not.
  PointCloud probe;
  add_patch(probe, rng, 2000, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.0, poster, 0.0);
  const Rgb other{200, 240, 143};  // 69.6 units from the white, 80 from the print
  add_patch(probe, rng, 200, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.0, solid(other), 0.0);
  const NdtScores s = r.model.query(probe);
  for (std::size_t i = 0; i < probe.size(); ++i) {
    ASSERT_EQ(s.colour_status[i], ScoreStatus::kScored);
    if (i < 2000) {
      EXPECT_LT(s.colour[i], 0.01F) << i;
    } else {
      EXPECT_GT(s.colour[i], 0.99F) << i;
    }
  }
}

TEST(NdtBuild, CameraNoiseTailsGetNoGaussianOfTheirOwn) {
  // Uniform paint with 3 RGB units of camera noise: none of 20 000 returns lies outside
  // the colour support (2 floor sigmas beyond the second-moment width), so no split.
  std::mt19937 rng(12);
  PointCloud cloud;
  add_patch(cloud, rng, 20000, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002,
            solid(Rgb{150, 100, 80}), 3.0);
  const NdtBuildResult r = build_colour_ndt(cloud, NdtParams{});
  EXPECT_EQ(r.stats.colour_splits, 0U);
  EXPECT_EQ(r.model.gaussians().size(), 1U);
}

TEST(NdtBuild, TaskRunnerDoesNotChangeTheModel) {
  // A room corner with a two-coloured floor, 200k points: several binning chunks, cells
  // that split in space and colour. The model must be the same bytes however the
  // build's tasks run: in order, in reverse, or on 4 threads.
  std::mt19937 rng(8);
  PointCloud cloud;
  const auto tiles = [](double u, double v) {
    return (static_cast<int>(u * 7) + static_cast<int>(v * 7)) % 2 != 0 ? Rgb{200, 60, 60}
                                                                        : Rgb{60, 60, 200};
  };
  add_patch(cloud, rng, 100000, {0, 0, 0}, {3, 0, 0}, {0, 3, 0}, 0.003, tiles, 2.0);
  add_patch(cloud, rng, 50000, {0, 0, 0}, {3, 0, 0}, {0, 0, 2}, 0.003, solid(kGrey), 2.0);
  add_patch(cloud, rng, 50000, {0, 0, 0}, {0, 3, 0}, {0, 0, 2}, 0.003, solid(kGrey), 2.0);
  const NdtBuildResult sequential = build_colour_ndt(cloud);
  ASSERT_GT(sequential.stats.spatial_splits, 0U);
  ASSERT_GT(sequential.stats.colour_splits, 0U);
  const std::vector<std::uint8_t> bytes = sequential.model.serialise();

  const NdtTaskRunner reverse = [](std::size_t n, const std::function<void(std::size_t)>& task) {
    for (std::size_t i = n; i-- > 0;) task(i);
  };
  const NdtTaskRunner threads = [](std::size_t n, const std::function<void(std::size_t)>& task) {
    std::atomic<std::size_t> next{0};
    const auto work = [&] {
      for (std::size_t i = next++; i < n; i = next++) task(i);
    };
    std::vector<std::thread> pool;
    for (int t = 0; t < 4; ++t) pool.emplace_back(work);
    for (std::thread& th : pool) th.join();
  };
  for (const NdtTaskRunner* run : {&reverse, &threads}) {
    const NdtBuildResult r = build_colour_ndt(cloud, NdtParams{}, *run);
    EXPECT_EQ(r.model.serialise(), bytes);
    EXPECT_EQ(r.stats.gaussians, sequential.stats.gaussians);
    EXPECT_EQ(r.stats.spatial_splits, sequential.stats.spatial_splits);
    EXPECT_EQ(r.stats.colour_splits, sequential.stats.colour_splits);
    EXPECT_EQ(r.stats.used_points, sequential.stats.used_points);
  }
}

TEST(NdtBuild, EmptyCloudGivesEmptyModel) {
  const NdtBuildResult r = build_colour_ndt(PointCloud{});
  EXPECT_TRUE(r.model.empty());
  EXPECT_EQ(r.stats.gaussians, 0U);
  EXPECT_EQ(r.stats.occupied_cells, 0U);
  EXPECT_FALSE(r.model.bounds().has_value());
  const NdtPointScore s = r.model.score(Eigen::Vector3f(1, 2, 3), &kGrey);
  EXPECT_EQ(s.spatial_status, ScoreStatus::kNoModel);
  EXPECT_EQ(s.colour_status, ScoreStatus::kNoModel);
  EXPECT_TRUE(std::isnan(s.spatial));
}

TEST(NdtBuild, NonFinitePointsAreSkippedAndCounted) {
  std::mt19937 rng(5);
  PointCloud cloud;
  add_patch(cloud, rng, 100, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002, solid(kGrey));
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  cloud.push_back({kNaN, 0, 0}, kGrey);
  cloud.push_back({0, kInf, 0}, kGrey);
  cloud.push_back({0, 0, -kInf}, kGrey);
  cloud.push_back({kNaN, kNaN, kNaN}, kGrey);
  cloud.push_back({1e30F, 0, 0}, kGrey);  // finite, beyond the grid
  const NdtBuildResult r = build_colour_ndt(cloud);
  EXPECT_EQ(r.stats.input_points, 105U);
  EXPECT_EQ(r.stats.skipped_non_finite, 4U);
  EXPECT_EQ(r.stats.skipped_out_of_range, 1U);
  EXPECT_EQ(r.stats.used_points, 100U);
  ASSERT_EQ(r.model.gaussians().size(), 1U);
  EXPECT_TRUE(r.model.gaussians()[0].mean.allFinite());
  const NdtScores s = r.model.query(cloud);
  EXPECT_EQ(s.spatial_status[100], ScoreStatus::kInvalidPoint);
  EXPECT_EQ(s.colour_status[103], ScoreStatus::kInvalidPoint);
  EXPECT_EQ(s.spatial_status[104], ScoreStatus::kNoModel);
}

TEST(NdtBuild, IdenticalPointsGiveTheFloorCovariance) {
  PointCloud cloud;
  for (int i = 0; i < 50; ++i) cloud.push_back({0.3F, 0.2F, 0.1F}, kGrey);
  const NdtParams params;
  const NdtBuildResult r = build_colour_ndt(cloud, params);
  ASSERT_EQ(r.model.gaussians().size(), 1U);
  const NdtGaussian& g = r.model.gaussians()[0];
  EXPECT_EQ(g.mean, Eigen::Vector3f(0.3F, 0.2F, 0.1F));
  const double floor = params.spatial_noise_sigma * params.spatial_noise_sigma;
  // Zero covariance raised to floor * I; float rounding of 1e-4 is ~1e-11.
  EXPECT_LT((g.covariance.cast<double>() - floor * Eigen::Matrix3d::Identity()).norm(), 1e-9);
  const double cfloor = params.colour_noise_sigma * params.colour_noise_sigma;
  EXPECT_LT((g.colour_covariance.cast<double>() - cfloor * Eigen::Matrix3d::Identity()).norm(),
            1e-5);
  // The point itself is explained, and so is anything within the query's tolerance of
  // 1.5 floor-sigmas (1.5 cm; the support of a point is empty). 2.5 sigmas off is 1 sigma
  // beyond: d^2 = 1, 1 - exp(-1) = 0.632 (float rounding of the offset: 1e-4); 5 sigmas
  // off, d^2 = 12.25.
  EXPECT_LT(r.model.score({0.3F, 0.2F, 0.1F}, &kGrey).spatial, 1e-6F);
  EXPECT_LT(r.model.score({0.314F, 0.2F, 0.1F}, &kGrey).spatial, 1e-6F);
  EXPECT_NEAR(r.model.score({0.325F, 0.2F, 0.1F}, &kGrey).spatial, 1.0 - std::exp(-1.0), 1e-4);
  EXPECT_GT(r.model.score({0.35F, 0.2F, 0.1F}, &kGrey).spatial, 0.999F);
}

TEST(NdtBuild, RatioCapConditionsLargeCellsWithoutThickeningThem) {
  // A wall filling a 2 m cell, 2 mm noise: in-plane variance (1.96 m)^2 / 12 = 0.32 m^2.
  // The ratio cap (1000) raises the thin axis to 3.2e-4 m^2 (1.8 cm), above the floor
  // (1 cm, 1e-4 m^2); with the cap out of the way (1e9) the floor decides.
  std::mt19937 rng(9);
  PointCloud cloud;
  add_patch(cloud, rng, 4000, {0.02, 0.02, 1.0}, {1.96, 0, 0}, {0, 1.96, 0}, 0.002, solid(kGrey));
  NdtParams params;
  params.cell_size = 2.0;
  const NdtBuildResult capped = build_colour_ndt(cloud, params);
  ASSERT_EQ(capped.model.gaussians().size(), 1U);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(
      capped.model.gaussians()[0].covariance.cast<double>());
  const Eigen::Vector3d lambda = es.eigenvalues();
  // Exactly the cap up to the float storage of the covariance (relative 1e-6 of 0.32).
  EXPECT_NEAR(lambda[0], lambda[2] / params.max_eigenvalue_ratio, 1e-6);
  EXPECT_GT(lambda[0], 3.0 * params.spatial_noise_sigma * params.spatial_noise_sigma);
  params.max_eigenvalue_ratio = 1e9;
  const NdtBuildResult floored = build_colour_ndt(cloud, params);
  EXPECT_NEAR(smallest_sigma(floored.model.gaussians()[0].covariance), params.spatial_noise_sigma,
              1e-5);
  // The cap conditions the inverse but is not extent: 3.5 cm off the wall is 2 cm beyond
  // the 1.5-sigma tolerance band, d^2 = 0.02^2 / 3.2e-4 = 1.25, score 0.71 (it would be 0
  // if the raised variance counted as support: half-width sqrt(6 x 2.2e-4) = 3.6 cm).
  // With the floor alone, d^2 = 0.02^2 / 1e-4 = 4, score 0.98. Tolerances: the fitted
  // plane's offset (~0.1 mm) moves d^2 by ~1%.
  const Eigen::Vector3f off(1.0F, 1.0F, 1.035F);
  EXPECT_NEAR(capped.model.score(off, &kGrey).spatial, 1.0 - std::exp(-1.25), 0.02);
  EXPECT_NEAR(floored.model.score(off, &kGrey).spatial, 1.0 - std::exp(-4.0), 0.01);
  // On the wall both explain the point.
  EXPECT_LT(capped.model.score({1.0F, 1.0F, 1.0F}, &kGrey).spatial, 1e-3F);
}

TEST(NdtBuild, CellsBelowMinPointsGetNoGaussian) {
  PointCloud cloud;
  for (int c = 0; c < 10; ++c) {
    for (int i = 0; i < 4; ++i)
      cloud.push_back(
          {0.5F * static_cast<float>(c) + 0.1F + 0.05F * static_cast<float>(i), 0.1F, 0.1F}, kGrey);
  }
  const NdtBuildResult r = build_colour_ndt(cloud);
  EXPECT_EQ(r.stats.occupied_cells, 10U);
  EXPECT_EQ(r.stats.sparse_cells, 10U);
  EXPECT_EQ(r.stats.gaussians, 0U);
  EXPECT_EQ(r.model.score({0.15F, 0.1F, 0.1F}, &kGrey).spatial_status, ScoreStatus::kNoModel);
}

TEST(NdtBuild, UncolouredPointsCountOnlySpatially) {
  std::mt19937 rng(6);
  PointCloud cloud;
  add_patch(cloud, rng, 100, {0.01, 0.01, 0.2}, {0.48, 0, 0}, {0, 0.48, 0}, 0.002, solid(kGrey));
  for (std::size_t i = 0; i < 97; ++i) cloud.colour_valid[i] = 0;  // 3 coloured: < 5
  const NdtBuildResult r = build_colour_ndt(cloud);
  ASSERT_EQ(r.model.gaussians().size(), 1U);
  EXPECT_EQ(r.model.gaussians()[0].point_count, 100U);
  EXPECT_FALSE(r.model.gaussians()[0].has_colour());
  EXPECT_FALSE(r.model.has_colour());
  const NdtPointScore s = r.model.score({0.25F, 0.25F, 0.2F}, &kGrey);
  EXPECT_EQ(s.spatial_status, ScoreStatus::kScored);
  EXPECT_EQ(s.colour_status, ScoreStatus::kNoColourModel);
  EXPECT_EQ(r.model.score({0.25F, 0.25F, 0.2F}, nullptr).colour_status, ScoreStatus::kNotColoured);

  for (std::size_t i = 0; i < 10; ++i) cloud.colour_valid[i] = 1;  // 13 coloured
  const NdtGaussian g = build_colour_ndt(cloud).model.gaussians()[0];
  EXPECT_EQ(g.point_count, 100U);
  EXPECT_EQ(g.colour_point_count, 13U);
}

TEST(NdtBuild, AcrossHalfWidthIsExtentNotNoise) {
  // One wall with 1.5 cm of noise (above the 1 cm floor, as range noise plus the scatter
  // between reference scans give): its spread across is noise, not extent. The second-
  // moment width sqrt(6 (lambda - floor^2)) made it 2.7 cm thick; the non-Gaussian part
  // of the spread is 0.
  std::mt19937 rng(31);
  PointCloud wall;
  add_patch(wall, rng, 4000, {0.25, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.015, solid(kGrey));
  const NdtBuildResult one = build_colour_ndt(wall);
  ASSERT_EQ(one.model.gaussians().size(), 1U);
  const NdtGaussian& w = one.model.gaussians()[0];
  EXPECT_EQ(w.across_half_width, 0.0F);
  // A point 5 cm in front of it (3 cm past the 2-sigma tolerance) is a change: d^2 =
  // 0.03^2 / 0.015^2 = 4. The old width explained it up to 4.7 cm.
  EXPECT_NEAR(one.model.score({0.20F, 0.25F, 0.25F}, &kGrey).spatial, 1.0 - std::exp(-4.0), 0.05);
  // Two layers 6 cm apart, 3 mm noise (a wall and a board in front of it in one cell):
  // their extent is real. sqrt(3) s with s = 3 cm estimated from the kurtosis of two
  // layers (m4 = s^4, taken as a uniform's 1.8 s^4) gives 5.9 cm; the measured extents
  // (3 cm either side plus the noise) and the second-moment width (7.3 cm) bound it too.
  PointCloud two;
  add_patch(two, rng, 3000, {0.22, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.003, solid(kGrey));
  add_patch(two, rng, 3000, {0.28, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.003, solid(kGrey));
  NdtParams no_split;
  no_split.split = false;
  const NdtBuildResult layers = build_colour_ndt(two, no_split);
  ASSERT_EQ(layers.model.gaussians().size(), 1U);
  // 0.5 cm: the standard-error correction and the sampling of 6000 points.
  EXPECT_NEAR(layers.model.gaussians()[0].across_half_width, 0.059F, 0.005F);
  // Both layers are explained, and the space between them.
  for (float x : {0.22F, 0.25F, 0.28F}) {
    EXPECT_EQ(layers.model.score({x, 0.25F, 0.25F}, &kGrey).spatial, 0.0F) << x;
  }
}

TEST(NdtBuild, RejectsNonsenseParameters) {
  NdtParams p;
  p.cell_size = 0.0;
  EXPECT_THROW(build_colour_ndt(PointCloud{}, p), std::invalid_argument);
  p = {};
  p.min_points = 1;
  EXPECT_THROW(build_colour_ndt(PointCloud{}, p), std::invalid_argument);
  p = {};
  p.spatial_noise_sigma = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(build_colour_ndt(PointCloud{}, p), std::invalid_argument);
  p = {};
  p.max_eigenvalue_ratio = 0.5;
  EXPECT_THROW(build_colour_ndt(PointCloud{}, p), std::invalid_argument);
}

TEST(NdtBuild, ExposesCellsAndBounds) {
  std::mt19937 rng(7);
  PointCloud cloud;
  add_patch(cloud, rng, 400, {-0.49, 0.01, 0.2}, {0.98, 0, 0}, {0, 0.48, 0}, 0.002, solid(kGrey));
  const NdtBuildResult r = build_colour_ndt(cloud);
  EXPECT_EQ(r.model.cell_count(), 2U);
  const std::optional<CellIndex> c = r.model.cell_of({-0.1F, 0.3F, 0.2F});
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(*c, (CellIndex{-1, 0, 0}));
  EXPECT_EQ(r.model.gaussians_in(*c).size(), 1U);
  EXPECT_TRUE(r.model.gaussians_in(CellIndex{5, 5, 5}).empty());
  const Eigen::AlignedBox3f box = *r.model.bounds();
  EXPECT_EQ(box.min(), Eigen::Vector3f(-0.5F, 0.0F, 0.0F));
  EXPECT_EQ(box.max(), Eigen::Vector3f(0.5F, 0.5F, 0.5F));
}

}  // namespace
}  // namespace patrol
