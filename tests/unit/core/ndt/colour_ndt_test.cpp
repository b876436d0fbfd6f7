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
  strict.support_tolerance = 0.0;
  const std::array<double, 3> without = stats(strict);
  EXPECT_GT(without[1], 0.5);
  EXPECT_GT(without[2], 0.4);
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
