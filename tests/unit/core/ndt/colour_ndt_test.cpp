// Difference scores (paper Sec. V) of the Colour 3D-NDT.

#include "core/ndt/colour_ndt.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "core/colour/illumination.hpp"
#include "tests/unit/core/ndt/ndt_test_scenes.hpp"

namespace patrol {
namespace {

using ndt_test::add_patch;
using ndt_test::solid;

constexpr Rgb kGrey{128, 128, 128};

// A floor at z = 0.25 over 3 x 3 cells of 0.5 m, 3 mm noise, 1000 points per cell.
PointCloud floor_cloud(std::mt19937& rng) {
  PointCloud cloud;
  add_patch(cloud, rng, 9000, {0, 0, 0.25}, {1.5, 0, 0}, {0, 1.5, 0}, 0.003, solid(kGrey));
  return cloud;
}

// Probes exactly on (offset 0) or off the floor, over x, y in [lo, hi].
PointCloud floor_probes(std::mt19937& rng, double lo, double hi, double offset) {
  PointCloud probes;
  add_patch(probes, rng, 2000, {lo, lo, 0.25 + offset}, {hi - lo, 0, 0}, {0, hi - lo, 0}, 0.0,
            solid(kGrey));
  return probes;
}

TEST(NdtQuery, PlaneScoresLowOnAndHighOffTheSurface) {
  std::mt19937 rng(11);
  const NdtBuildResult r = build_colour_ndt(floor_cloud(rng));
  ASSERT_EQ(r.stats.gaussians, 9U);
  // Default query (support distance, neighbours): anywhere on the plane, cell borders
  // included, d^2 is the fitted plane's offset (~0.1 mm vs a 1 cm floor): ~1e-4.
  const NdtScores on = r.model.query(floor_probes(rng, 0.02, 1.48, 0.0));
  for (std::size_t i = 0; i < on.size(); ++i) {
    ASSERT_EQ(on.spatial_status[i], ScoreStatus::kScored);
    EXPECT_LT(on.spatial[i], 0.1F);
  }
  // 5 cm is 5 floor-sigmas: d^2 = 25, score 1 - 1e-11.
  for (double offset : {0.05, -0.05}) {
    const NdtScores off = r.model.query(floor_probes(rng, 0.02, 1.48, offset));
    for (std::size_t i = 0; i < off.size(); ++i) EXPECT_GT(off.spatial[i], 0.9F);
  }
}

TEST(NdtQuery, PaperMahalanobisFlagsMostOfAnUnchangedPlane) {
  // Eq. 6 as printed, own cell only (the paper's query): in the plane a cell's Gaussian
  // has the variance of a uniform 0.5 m interval, L^2/12, so over the cell
  // E[exp(-d^2)] = (sqrt(pi/12) erf(sqrt(3)))^2 = 0.2544 and the mean score is 0.746.
  // Tolerance 0.02: Monte Carlo error of 2000 probes (0.006) and of the fitted variance
  // from 1000 points (~0.005), three times over.
  std::mt19937 rng(12);
  const NdtBuildResult r = build_colour_ndt(floor_cloud(rng));
  const NdtQueryParams paper{NeighbourCandidates::kOwnCell, ScoreDistance::kMahalanobis};
  const PointCloud probes = floor_probes(rng, 0.5, 1.0, 0.0);  // the centre cell
  const NdtScores s = r.model.query(probes, paper);
  double mean = 0.0;
  for (float v : s.spatial) mean += static_cast<double>(v);
  mean /= static_cast<double>(s.size());
  const double expected = 1.0 - std::pow(std::sqrt(M_PI / 12.0) * std::erf(std::sqrt(3.0)), 2);
  EXPECT_NEAR(mean, expected, 0.02);
  // At the cell mean it agrees with the support distance; 5 cm off too.
  const Eigen::Vector3f mean_point = r.model.gaussians_in({1, 1, 0})[0].mean;
  EXPECT_LT(r.model.score(mean_point, &kGrey, paper).spatial, 0.1F);
  EXPECT_GT(r.model.score(mean_point + Eigen::Vector3f(0, 0, 0.05F), &kGrey, paper).spatial, 0.9F);
}

TEST(NdtQuery, CellBorderPointNeedsNeighbourCandidates) {
  // A floor patch filling cell (0, 0, 0) and, in cell (1, 0, 0), only a wall at x = 0.95.
  // The probe continues the floor 5 mm into cell (1, 0, 0).
  std::mt19937 rng(13);
  PointCloud cloud;
  add_patch(cloud, rng, 1000, {0.0, 0.0, 0.25}, {0.5, 0, 0}, {0, 0.5, 0}, 0.003, solid(kGrey));
  add_patch(cloud, rng, 1000, {0.95, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.003, solid(kGrey));
  const NdtBuildResult r = build_colour_ndt(cloud);
  ASSERT_EQ(r.stats.gaussians, 2U);
  const Eigen::Vector3f probe(0.505F, 0.25F, 0.25F);
  ASSERT_EQ(*r.model.cell_of(probe), (CellIndex{1, 0, 0}));
  for (ScoreDistance d : {ScoreDistance::kOutsideSupport, ScoreDistance::kMahalanobis}) {
    // Own cell only: the wall's Gaussian is 0.445 m = 44 floor-sigmas away.
    EXPECT_GT(r.model.score(probe, &kGrey, {NeighbourCandidates::kOwnCell, d}).spatial, 0.999F);
  }
  // With neighbours the floor explains it: inside its support, d^2 ~ 0. The probe is in
  // the lower half of its cell along x, so the near-corner candidates include the floor's
  // cell too.
  EXPECT_LT(
      r.model
          .score(probe, &kGrey, {NeighbourCandidates::kNearCorner, ScoreDistance::kOutsideSupport})
          .spatial,
      0.01F);
  EXPECT_LT(
      r.model.score(probe, &kGrey, {NeighbourCandidates::kAll, ScoreDistance::kOutsideSupport})
          .spatial,
      0.01F);
  // Eq. 6 as printed does not profit: the probe is ~1.75 sigma from the floor's mean
  // along x (0.255 m / 0.144 m), exp(-3.1) = 0.045, so it scores ~0.95 anyway.
  EXPECT_GT(r.model.score(probe, &kGrey, {NeighbourCandidates::kAll, ScoreDistance::kMahalanobis})
                .spatial,
            0.9F);
  // Beyond the floor in an empty cell there is no model without neighbours.
  const Eigen::Vector3f empty_cell(0.25F, 0.505F, 0.25F);
  EXPECT_EQ(r.model
                .score(empty_cell, &kGrey,
                       {NeighbourCandidates::kOwnCell, ScoreDistance::kOutsideSupport})
                .spatial_status,
            ScoreStatus::kNoModel);
  EXPECT_LT(r.model.score(empty_cell, &kGrey).spatial, 0.01F);
  // Two cells away nothing is a candidate.
  EXPECT_EQ(r.model.score({0.25F, 1.2F, 0.25F}, &kGrey).spatial_status, ScoreStatus::kNoModel);
}

double luma(Rgb c) { return 0.299 * c.r + 0.587 * c.g + 0.114 * c.b; }

Rgb scaled(Rgb c, double k) {
  const auto s = [k](std::uint8_t v) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v * k), 0L, 255L));
  };
  return {s(c.r), s(c.g), s(c.b)};
}

TEST(NdtQuery, ColourScoreIgnoresBrightnessButSeesHue) {
  // A wall painted `paint`, camera noise 4 RGB units, normalised (Sec. IV-B).
  std::mt19937 rng(14);
  const Rgb paint{180, 120, 60};
  PointCloud wall;
  add_patch(wall, rng, 2000, {0.1, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.003, solid(paint), 4.0);
  PointCloud normalised_wall = wall;
  normalise_illumination(normalised_wall);
  const NdtBuildResult r = build_colour_ndt(normalised_wall);
  ASSERT_EQ(r.stats.gaussians, 1U);

  const auto colour_scores = [&](Rgb c, const ColourNdt& model, bool normalise) {
    PointCloud probes;
    add_patch(probes, rng, 200, {0.1, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.0, solid(c));
    if (normalise) normalise_illumination(probes);
    return model.query(probes).colour;
  };
  // The same paint under 0.6x light: after normalisation it differs from the model's
  // mean by the 8-bit rounding of the darker pixel (1 to 2 units), inside the support
  // of 4-unit noise (half-width ~5 units): scores ~0.
  for (float s : colour_scores(scaled(paint, 0.6), r.model, true)) EXPECT_LT(s, 0.1F);
  // A different hue at the same brightness: tens of units away, scores ~1.
  Rgb other{70, 130, 190};
  other = scaled(other, luma(paint) / luma(other));
  ASSERT_NEAR(luma(other), luma(paint), 1.0);
  for (float s : colour_scores(other, r.model, true)) EXPECT_GT(s, 0.9F);
  // Control: without normalisation the darker light alone is a "change".
  const NdtBuildResult raw = build_colour_ndt(wall);
  for (float s : colour_scores(scaled(paint, 0.6), raw.model, false)) EXPECT_GT(s, 0.9F);
}

TEST(NdtQuery, NoisyResamplingOfAnUnchangedWallScoresLow) {
  // A wall sampled twice, each time with 3 mm range noise and camera noise of 3 RGB
  // units (the default floors are 1 cm and 3 units). Query points carry noise of their
  // own; the support tolerance (2 floor sigmas) is what keeps them from being flagged.
  std::mt19937 rng(16);
  const Rgb paint{150, 130, 110};
  const auto sample = [&](int n) {
    PointCloud wall;
    add_patch(wall, rng, n, {0.1, 0.0, 0.0}, {0, 0.5, 0}, {0, 0, 0.5}, 0.003, solid(paint), 3.0);
    return wall;
  };
  const NdtBuildResult r = build_colour_ndt(sample(2000));
  ASSERT_EQ(r.stats.gaussians, 1U);
  const PointCloud probes = sample(2000);
  const auto stats = [&](const NdtQueryParams& q) {
    const NdtScores s = r.model.query(probes, q);
    double mean_spatial = 0.0;
    double mean_colour = 0.0;
    double flagged = 0.0;
    for (std::size_t i = 0; i < s.size(); ++i) {
      mean_spatial += static_cast<double>(s.spatial[i]);
      mean_colour += static_cast<double>(s.colour[i]);
      flagged += s.colour[i] > 0.5F ? 1.0 : 0.0;
    }
    const auto n = static_cast<double>(s.size());
    return std::array<double, 3>{mean_spatial / n, mean_colour / n, flagged / n};
  };
  // Default: a channel leaves the band only beyond ~2.2 noise sigmas (2.6%), and then by
  // little. Measured (this seed): mean spatial score 0, mean colour score 0.017, 0.9%
  // of points above 0.5; the bounds are 3x that.
  const std::array<double, 3> with = stats({});
  EXPECT_LT(with[0], 0.01);
  EXPECT_LT(with[1], 0.05);
  EXPECT_LT(with[2], 0.03);
  // Without the tolerance the colour of most unchanged points is "different": each
  // channel's noise is ~1 floor sigma, d^2 ~ 2 summed over 3 channels. Measured: mean
  // colour score 0.70, 76% above 0.5.
  NdtQueryParams strict;
  strict.spatial_tolerance = 0.0;
  strict.colour_tolerance = 0.0;
  const std::array<double, 3> without = stats(strict);
  EXPECT_GT(without[1], 0.5);
  EXPECT_GT(without[2], 0.4);
}

// A 0.3 x 0.45 m rectangle (the floor at z = 0.25 between x = 0.05 and 0.35, y 0.025 and
// 0.475) inside one 0.5 m cell, 3000 points, 3 mm noise.
NdtBuildResult rectangle_model(std::uint32_t seed) {
  std::mt19937 rng(seed);
  PointCloud cloud;
  add_patch(cloud, rng, 3000, {0.05, 0.025, 0.25}, {0.3, 0, 0}, {0, 0.45, 0}, 0.003, solid(kGrey));
  return build_colour_ndt(cloud);
}

TEST(NdtQuery, SupportOfARectangleEndsAtItsEdge) {
  // A 0.3 x 0.45 m rectangle (the floor at z = 0.25 between x = 0.05 and 0.35) inside
  // one 0.5 m cell, 3 mm noise. Its support is where the reference had points: it ends
  // at x = 0.35, plus the 1.5-sigma tolerance (1.5 cm). The second-moment width sqrt(6) s,
  // s = 0.3 / sqrt(12), would end 6.2 cm past the edge (7.7 cm with the tolerance).
  const NdtBuildResult r = rectangle_model(17);
  ASSERT_EQ(r.stats.gaussians, 1U);
  const NdtGaussian& g = r.model.gaussians()[0];
  // The measured box ends at the edge within the sampling gap (0.3 m / 3000 points,
  // ~0.1 mm expected; 1 mm allowed) and, across, within the noise (3 mm, <= 4 sigma).
  EXPECT_NEAR(g.mean.x() + g.box_high.x(), 0.35F, 1e-3F);
  EXPECT_NEAR(g.mean.x() + g.box_low.x(), 0.05F, 1e-3F);
  EXPECT_LT(g.box_high.z(), 0.013F);
  const NdtQueryParams own{NeighbourCandidates::kOwnCell, ScoreDistance::kOutsideSupport};
  const auto score_at = [&](double x) {
    return static_cast<double>(
        r.model.score({static_cast<float>(x), 0.25F, g.mean.z()}, &kGrey, own).spatial);
  };
  // Inside the support and the tolerance: exactly explained.
  EXPECT_EQ(score_at(0.20), 0.0);
  EXPECT_EQ(score_at(0.35 + 0.014), 0.0);
  // 1 cm past the tolerance, no longer.
  EXPECT_GT(score_at(0.35 + 0.025), 0.0);
  // 3 cm past it, d^2 is that of the excess along the rectangle's x axis, s^2 = 0.3^2 /
  // 12 (taken from the fitted covariance): 1 - exp(-0.03^2 / s^2) = 0.11, if its principal
  // axes were exactly x and y. Sampling turns them by a degree or two, and the box along
  // them then reaches up to ~0.45/2 sin(2 deg) = 8 mm past the edge's middle; the box
  // along x, y, z still ends there, and bounds d^2 below by 0.03^2 / lambda_max
  // (lambda_max = 0.45^2 / 12): 0.052. 5% for the fitted variances (3000 points).
  const double s2x = static_cast<double>(g.covariance(0, 0));
  const double s2y = static_cast<double>(g.covariance(1, 1));
  const double beyond = 0.03;
  const double s = score_at(0.35 + 0.015 + beyond);
  EXPECT_GT(s, 0.95 * (1.0 - std::exp(-beyond * beyond / s2y)));
  EXPECT_LT(s, 1.05 * (1.0 - std::exp(-beyond * beyond / s2x)));
  // The second-moment width would have explained it: 5 cm past the edge is inside it.
  EXPECT_LT(0.35 + 0.05, static_cast<double>(g.mean.x()) + std::sqrt(6.0 * (s2x - 1e-4)));
}

TEST(NdtQuery, SpatialSupportIsWhatTheQueryScoresAgainst) {
  // spatial_support() is the one definition of a Gaussian's support: the query's d_s^2 of
  // a single-Gaussian model is SpatialSupport::distance2 with the query's margin, on the
  // rectangle, past its edges, off its plane and beyond its corners alike.
  const NdtBuildResult r = rectangle_model(19);
  ASSERT_EQ(r.stats.gaussians, 1U);
  const NdtGaussian& g = r.model.gaussians()[0];
  std::mt19937 rng(20);
  const SpatialSupport s = spatial_support(g, r.model.params());
  const NdtQueryParams own{NeighbourCandidates::kOwnCell, ScoreDistance::kOutsideSupport};
  const auto margin = static_cast<float>(spatial_support_margin(r.model.params(), own));
  EXPECT_FLOAT_EQ(margin, 0.015F);
  std::uniform_real_distribution<float> u(0.0F, 0.5F);
  std::uniform_real_distribution<float> across(-0.06F, 0.06F);
  std::size_t inside = 0;
  std::size_t outside = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3f p(u(rng), u(rng), g.mean.z() + across(rng));
    const float score = r.model.score(p, &kGrey, own).spatial;
    const float d2 = s.distance2(p, margin);
    // Float tables and float arithmetic in another order: 1e-5 of the score.
    EXPECT_NEAR(score, 1.0F - std::exp(-d2), 1e-5F) << p.transpose();
    EXPECT_EQ(s.holds(p, margin), score == 0.0F) << p.transpose();
    (score == 0.0F ? inside : outside) += 1;
    EXPECT_EQ(s.gap2(p, margin) == 0.0F, s.holds(p, margin)) << p.transpose();
  }
  // Both sides of the support were probed.
  EXPECT_GT(inside, 200U);
  EXPECT_GT(outside, 200U);
  // In metres: 5 cm past the middle of the edge at x = 0.35 (in the plane), and 3 cm off
  // the plane in the middle (no across extent: a single noisy plane). The box ends at the
  // edge within the sampling gap, the tilt of the axes adds < 1 mm at the middle.
  EXPECT_NEAR(std::sqrt(s.gap2({0.40F, 0.25F, g.mean.z()}, 0.0F)), 0.05F, 1.5e-3F);
  EXPECT_NEAR(std::sqrt(s.gap2({0.20F, 0.25F, g.mean.z() + 0.03F}, 0.0F)), 0.03F, 1e-3F);
  // The Mahalanobis query has no margin.
  EXPECT_EQ(spatial_support_margin(r.model.params(),
                                   {NeighbourCandidates::kOwnCell, ScoreDistance::kMahalanobis}),
            0.0);
}

TEST(NdtQuery, ColourSupportIsWhatTheQueryScoresAgainst) {
  // colour_support() is the query's colour support: on the Gaussian's own patch a colour
  // scores 0 exactly where ColourSupport::holds it with the query's margin.
  std::mt19937 rng(21);
  PointCloud cloud;
  add_patch(cloud, rng, 3000, {0.05, 0.025, 0.25}, {0.3, 0, 0}, {0, 0.45, 0}, 0.003,
            solid(Rgb{120, 140, 100}), 6.0);
  const NdtBuildResult r = build_colour_ndt(cloud);
  ASSERT_EQ(r.stats.gaussians, 1U);
  const NdtGaussian& g = r.model.gaussians()[0];
  const ColourSupport s = colour_support(g, r.model.params());
  const NdtQueryParams own{NeighbourCandidates::kOwnCell, ScoreDistance::kOutsideSupport};
  const auto margin = static_cast<float>(colour_support_margin(r.model.params(), own));
  EXPECT_FLOAT_EQ(margin, 6.0F);
  std::uniform_real_distribution<float> offset(-50.0F, 50.0F);
  std::size_t inside = 0;
  std::size_t outside = 0;
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3f c =
        g.colour_mean + Eigen::Vector3f(offset(rng), offset(rng), offset(rng));
    const Rgb rgb{static_cast<std::uint8_t>(std::lround(c.x())),
                  static_cast<std::uint8_t>(std::lround(c.y())),
                  static_cast<std::uint8_t>(std::lround(c.z()))};
    const Eigen::Vector3f exact(rgb.r, rgb.g, rgb.b);
    const NdtPointScore score = r.model.score(g.mean, &rgb, own);
    ASSERT_EQ(score.colour_status, ScoreStatus::kScored);
    EXPECT_EQ(s.holds(exact, margin), score.colour == 0.0F) << exact.transpose();
    (score.colour == 0.0F ? inside : outside) += 1;
  }
  EXPECT_GT(inside, 100U);
  EXPECT_GT(outside, 100U);
}

TEST(NdtQuery, SpatialAndColourAllowancesAreApart) {
  // Each tolerance widens its own support only. On the floor (plane fit ~0.1 mm, no
  // thickness beyond its Gaussian noise, across sigma = the 1 cm floor), a point 2.5 cm
  // above it is 1 cm past the default 1.5-sigma band, score 1 - exp(-1); with 2 sigmas
  // 0.5 cm past it, 1 - exp(-0.25). A colour 8 units off the uniform grey (colour
  // covariance at the 3-unit floor, no spread beyond it) lies inside the 2-sigma
  // ellipsoid (semi-axes sqrt(3) x 6) and outside the 1-sigma one: d_c^2 =
  // (1 - 5.196 / 8)^2 x 64 / 9, score 0.58.
  std::mt19937 rng(23);
  const NdtBuildResult r = build_colour_ndt(floor_cloud(rng));
  const Eigen::Vector3f above(0.75F, 0.75F, 0.275F);
  const Rgb tinted{136, 128, 128};
  const auto at = [&](double spatial, double colour) {
    NdtQueryParams q;
    q.spatial_tolerance = spatial;
    q.colour_tolerance = colour;
    return r.model.score(above, &tinted, q);
  };
  const NdtPointScore defaults = r.model.score(above, &tinted);
  EXPECT_NEAR(defaults.spatial, 1.0 - std::exp(-1.0), 0.03);
  EXPECT_EQ(defaults.colour, 0.0F);
  const NdtPointScore wider = at(2.0, 2.0);
  EXPECT_NEAR(wider.spatial, 1.0 - std::exp(-0.25), 0.03);
  EXPECT_EQ(wider.colour, 0.0F);
  const NdtPointScore narrow_colour = at(1.5, 1.0);
  EXPECT_EQ(narrow_colour.spatial, defaults.spatial);
  EXPECT_NEAR(narrow_colour.colour, 0.58, 0.03);
}

TEST(NdtQuery, SquarePatchEndsAtItsEdgesWhateverItsAxes) {
  // A 0.3 m square in a cell (x, y from 0.1 to 0.4): its two in-plane eigenvalues are
  // equal up to sampling, so its in-plane principal axes are arbitrary, and a box along
  // axes at 45 deg would reach 2x its half-width past the middle of an edge. The box
  // around the points along x, y, z bounds the support too.
  std::mt19937 rng(18);
  PointCloud cloud;
  add_patch(cloud, rng, 4000, {0.1, 0.1, 0.25}, {0.3, 0, 0}, {0, 0.3, 0}, 0.003, solid(kGrey));
  const NdtBuildResult r = build_colour_ndt(cloud);
  ASSERT_EQ(r.stats.gaussians, 1U);
  const NdtGaussian& g = r.model.gaussians()[0];
  const NdtQueryParams own{NeighbourCandidates::kOwnCell, ScoreDistance::kOutsideSupport};
  // 9 cm past the middle of each edge (7 cm past the tolerance), in the own cell: at
  // least the d^2 of those 7 cm along the largest in-plane variance (0.3^2 / 12):
  // 1 - exp(-0.653) = 0.48; 0.05 allowed for the fitted variance (4000 points).
  const double floor_score = 1.0 - std::exp(-0.07 * 0.07 / (0.3 * 0.3 / 12.0));
  for (const Eigen::Vector3f& p :
       {Eigen::Vector3f(0.49F, 0.25F, g.mean.z()), Eigen::Vector3f(0.01F, 0.25F, g.mean.z()),
        Eigen::Vector3f(0.25F, 0.49F, g.mean.z()), Eigen::Vector3f(0.25F, 0.01F, g.mean.z())}) {
    EXPECT_GT(static_cast<double>(r.model.score(p, &kGrey, own).spatial), floor_score - 0.05)
        << p.transpose();
  }
  // On the square, corners included, explained.
  EXPECT_EQ(r.model.score({0.11F, 0.39F, g.mean.z()}, &kGrey, own).spatial, 0.0F);
  EXPECT_EQ(r.model.score({0.39F, 0.39F, g.mean.z()}, &kGrey, own).spatial, 0.0F);
}

// A Gaussian whose colour covariance is R diag(9 - 1e-4, 9 - 2e-4, 9 - 3e-4) R^T: what a
// covariance raised to the floor (3 RGB units, 9 I) is, with its axes pinned to R's
// columns (the eigenvalues differ by 1e-4, far above float rounding) and, below the
// floor, no extent of its own.
ColourNdt isotropic_colour_model(const Eigen::Matrix3f& rotation) {
  NdtGaussian g;
  g.cell = {0, 0, 0};
  g.point_count = 100;
  g.mean = Eigen::Vector3f(0.25F, 0.25F, 0.25F);
  g.covariance = Eigen::Matrix3f::Identity() * 1e-4F;
  g.colour_point_count = 100;
  g.colour_mean = Eigen::Vector3f(128, 128, 128);
  g.colour_covariance =
      rotation * Eigen::Vector3f(8.9999F, 8.9998F, 8.9997F).asDiagonal() * rotation.transpose();
  return ColourNdt(NdtParams{}, {g});
}

TEST(NdtQuery, ColourScoreOfAnIsotropicGaussianDoesNotDependOnItsBasis) {
  // The colour support of an isotropic Gaussian is a sphere of radius sqrt(3) x 2 floor
  // sigmas = 10.39 units (through the corners of the old per-axis box): a colour off the
  // mean by `off` scores 1 - exp(-(off - 10.39)^2 / 9) whatever its eigenbasis. The box
  // along the axes made that depend on the basis: 8 units off along an axis scored 0.36,
  // along a diagonal 0.
  const Eigen::Matrix3f a = Eigen::Matrix3f::Identity();
  const Eigen::Matrix3f b =
      (Eigen::AngleAxisf(0.7F, Eigen::Vector3f(1, 2, 3).normalized())).toRotationMatrix();
  const ColourNdt in_a = isotropic_colour_model(a);
  const ColourNdt in_b = isotropic_colour_model(b);
  // The two models really have different axes.
  const Eigen::Matrix3d axes_a = principal_axes(in_a.gaussians()[0].colour_covariance).axes;
  const Eigen::Matrix3d axes_b = principal_axes(in_b.gaussians()[0].colour_covariance).axes;
  ASSERT_LT(std::abs(axes_a.col(0).dot(axes_b.col(0))), 0.99);
  const Eigen::Vector3f p = in_a.gaussians()[0].mean;
  const double radius = std::sqrt(3.0) * 6.0;
  for (const Eigen::Vector3f& dir :
       {Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(1, 1, 1).normalized(),
        Eigen::Vector3f(-2, 1, 0.5).normalized(), Eigen::Vector3f(b.col(1))}) {
    for (float length : {8.0F, 13.0F, 20.0F}) {
      const Eigen::Vector3f c = Eigen::Vector3f(128, 128, 128) + length * dir;
      // Rgb is 8 bits: the expectation takes the offset the rounding left.
      const Rgb rgb{static_cast<std::uint8_t>(std::lround(c.x())),
                    static_cast<std::uint8_t>(std::lround(c.y())),
                    static_cast<std::uint8_t>(std::lround(c.z()))};
      const double off =
          (Eigen::Vector3d(rgb.r, rgb.g, rgb.b) - Eigen::Vector3d(128, 128, 128)).norm();
      const double want =
          off > radius ? 1.0 - std::exp(-(off - radius) * (off - radius) / 9.0) : 0.0;
      const auto sa = static_cast<double>(in_a.score(p, &rgb).colour);
      const auto sb = static_cast<double>(in_b.score(p, &rgb).colour);
      // Float tables, eigenvalues 1e-5 apart relative: 1e-4.
      EXPECT_NEAR(sa, sb, 1e-4) << dir.transpose() << " x " << length;
      EXPECT_NEAR(sa, want, 1e-4) << dir.transpose() << " x " << length;
    }
  }
}

TEST(NdtQuery, RangesAndSinglePointsAgreeWithTheWholeCloud) {
  std::mt19937 rng(15);
  PointCloud cloud = floor_cloud(rng);
  const NdtBuildResult r = build_colour_ndt(cloud);
  PointCloud probes = floor_probes(rng, -0.3, 1.8, 0.01);
  probes.colour_valid[7] = 0;
  const NdtScores whole = r.model.query(probes);
  NdtScores parts;
  parts.resize(probes.size());
  const std::size_t n = probes.size();
  r.model.query(probes, n / 2, n, r.model.params().query, parts);
  r.model.query(probes, 0, n / 3, r.model.params().query, parts);
  r.model.query(probes, n / 3, n / 2, r.model.params().query, parts);
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(parts.spatial_status[i], whole.spatial_status[i]);
    ASSERT_EQ(parts.colour_status[i], whole.colour_status[i]);
    if (whole.spatial_status[i] == ScoreStatus::kScored) {
      ASSERT_EQ(parts.spatial[i], whole.spatial[i]);
    }
    const NdtPointScore s =
        r.model.score(probes.positions[i], probes.is_coloured(i) ? &probes.colours[i] : nullptr);
    ASSERT_EQ(s.spatial_status, whole.spatial_status[i]);
    if (s.spatial_status == ScoreStatus::kScored) {
      ASSERT_EQ(s.spatial, whole.spatial[i]);
    }
  }
  EXPECT_EQ(whole.colour_status[7], ScoreStatus::kNotColoured);
  EXPECT_TRUE(std::isnan(whole.colour[7]));
}

}  // namespace
}  // namespace patrol
