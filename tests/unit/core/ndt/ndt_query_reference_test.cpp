// The fast query (SIMD batches, pruning, settling, float tables) against a plain
// reference computation of the same scores (paper Sec. V, Eq. 6, 7) in double, straight
// from the model's Gaussians.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <vector>

#include "core/ndt/colour_ndt.hpp"
#include "tests/unit/core/ndt/ndt_test_scenes.hpp"

namespace patrol {
namespace {

using ndt_test::add_patch;

// The principal axes by the same decomposition as the model's (principal_axes): where
// eigenvalues are (nearly) equal, e.g. a colour covariance raised to the floor, the axes
// are arbitrary, and the spatial support (a box along them) with them. Only the
// arithmetic after it differs.
struct Axes {
  Eigen::Vector3d lambda;
  Eigen::Matrix3d to_axes;  // rows: the principal axes
  Eigen::Vector3d w;        // the second-moment half-width sqrt(6 (lambda - raised))
};
Axes axes_of(const Eigen::Matrix3f& cov, double floor_sigma, const NdtParams& p) {
  const PrincipalAxes pa = principal_axes(cov);
  const double raised =
      std::max(floor_sigma * floor_sigma, pa.lambda.maxCoeff() / p.max_eigenvalue_ratio);
  Axes a{pa.lambda, pa.axes.transpose(), Eigen::Vector3d::Zero()};
  for (int k = 0; k < 3; ++k) a.w[k] = std::sqrt(6.0 * std::max(pa.lambda[k] - raised, 0.0));
  return a;
}

// Spatial d^2 of `x` to a Gaussian, as ScoreDistance defines it, in double: with the
// support, the larger of the part beyond the measured extents (within the second-moment
// width and, across, the non-Gaussian spread) along the principal axes and the part beyond the box
// around the points along the largest axis.
double spatial_distance2(const Eigen::Vector3d& x, const NdtGaussian& g, const NdtParams& p,
                         ScoreDistance distance) {
  const Axes a = axes_of(g.covariance, p.spatial_noise_sigma, p);
  const Eigen::Vector3d d = x - g.mean.cast<double>();
  const Eigen::Vector3d y = a.to_axes * d;
  const double margin = p.query.spatial_tolerance * p.spatial_noise_sigma;
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    double u = y[k];
    if (distance == ScoreDistance::kOutsideSupport) {
      const double across = k == 0 ? static_cast<double>(g.across_half_width) : a.w[k];
      const double lo = std::max(static_cast<double>(g.extent_low[k]), -std::min(a.w[k], across));
      const double hi = std::min(static_cast<double>(g.extent_high[k]), std::min(a.w[k], across));
      u = std::max(std::max(y[k] - hi, lo - y[k]) - margin, 0.0);
    }
    d2 += u * u / a.lambda[k];
  }
  if (distance == ScoreDistance::kOutsideSupport) {
    double e2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double beyond = std::max(d[k] - static_cast<double>(g.box_high[k]),
                                     static_cast<double>(g.box_low[k]) - d[k]);
      const double e = std::max(beyond - margin, 0.0);
      e2 += e * e;
    }
    d2 = std::max(d2, e2 / a.lambda[2]);
  }
  return d2;
}

// Colour d^2 (Eq. 7): with the support, of the part of the offset outside the ellipsoid
// of semi-axes sqrt(3) (w + margin), along the ray from the mean.
double colour_distance2(const Eigen::Vector3d& x, const NdtGaussian& g, const NdtParams& p,
                        ScoreDistance distance) {
  const Axes a = axes_of(g.colour_covariance, p.colour_noise_sigma, p);
  const Eigen::Vector3d y = a.to_axes * (x - g.colour_mean.cast<double>());
  double m2 = 0.0;
  double r2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    m2 += y[k] * y[k] / a.lambda[k];
    const double semi =
        std::sqrt(3.0) * (a.w[k] + p.query.colour_tolerance * p.colour_noise_sigma);
    r2 += semi > 0.0 ? y[k] * y[k] / (semi * semi) : (y[k] == 0.0 ? 0.0 : 1e30);
  }
  if (distance != ScoreDistance::kOutsideSupport) return m2;
  if (r2 <= 1.0) return 0.0;
  const double f = 1.0 - 1.0 / std::sqrt(r2);
  return f * f * m2;
}

struct Reference {
  std::optional<double> spatial_d2;  // none: no candidate (kNoModel)
  // (d_s^2 + d_c^2, d_c^2) of every candidate with colour statistics.
  std::vector<std::pair<double, double>> joint;
};

Reference reference(const ColourNdt& m, const Eigen::Vector3f& p, const Rgb* c,
                    const NdtQueryParams& q) {
  const NdtParams& params = m.params();
  const auto inv = static_cast<float>(1.0 / params.cell_size);
  const Eigen::Vector3f s = p * inv;  // the query's own float arithmetic for the cell
  const CellIndex cell{static_cast<int>(std::floor(s.x())), static_cast<int>(std::floor(s.y())),
                       static_cast<int>(std::floor(s.z()))};
  const Eigen::Vector3f frac =
      s - Eigen::Vector3f(static_cast<float>(cell.x), static_cast<float>(cell.y),
                          static_cast<float>(cell.z));
  Reference r;
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dz = -1; dz <= 1; ++dz) {
        const bool own = dx == 0 && dy == 0 && dz == 0;
        if (q.neighbours == NeighbourCandidates::kOwnCell && !own) continue;
        if (q.neighbours == NeighbourCandidates::kNearCorner) {
          // Only the neighbours towards the half of the cell the point is in.
          const auto towards = [](int d, float f) { return d == 0 || (d > 0) == (f >= 0.5F); };
          if (!towards(dx, frac.x()) || !towards(dy, frac.y()) || !towards(dz, frac.z())) continue;
        }
        for (const NdtGaussian& g : m.gaussians_in({cell.x + dx, cell.y + dy, cell.z + dz})) {
          const double ds = spatial_distance2(p.cast<double>(), g, params, q.distance);
          r.spatial_d2 = std::min(r.spatial_d2.value_or(ds), ds);
          if (c != nullptr && g.has_colour()) {
            const double dc =
                colour_distance2(Eigen::Vector3d(c->r, c->g, c->b), g, params, q.distance);
            r.joint.emplace_back(ds + dc, dc);
          }
        }
      }
    }
  }
  return r;
}

double score_of(double d2) { return -std::expm1(-d2); }

// A model with spatial and colour splits: a floor at z = 0 (on a cell border) with red and
// blue stripes, a grey wall meeting it (a corner in one cell), a box; some points uncoloured.
PointCloud scene(std::mt19937& rng) {
  PointCloud cloud;
  const auto stripes = [](double u, double) {
    return std::fmod(u * 5.0, 1.0) < 0.5 ? Rgb{200, 40, 40} : Rgb{40, 60, 200};
  };
  add_patch(cloud, rng, 40000, {0, 0, 0}, {2, 0, 0}, {0, 2, 0}, 0.004, stripes, 3.0);
  add_patch(cloud, rng, 15000, {0, 0, 0}, {0, 2, 0}, {0, 0, 1}, 0.004,
            ndt_test::solid({128, 128, 128}), 3.0);
  add_patch(cloud, rng, 5000, {1.2, 1.2, 0.4}, {0.4, 0, 0}, {0, 0.4, 0}, 0.004,
            ndt_test::solid({40, 160, 60}), 3.0);
  for (std::size_t i = 0; i < cloud.size(); i += 23) cloud.colour_valid[i] = 0;
  return cloud;
}

// Probes: half resample the scene's surfaces offset by up to 10 cm with a random or the
// true colour, half anywhere in and around it; a few uncoloured or non-finite.
PointCloud probes(std::mt19937& rng, const PointCloud& model_cloud) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::uniform_int_distribution<int> channel(0, 255);
  PointCloud out;
  for (int i = 0; i < 20000; ++i) {
    Eigen::Vector3f p;
    Rgb c;
    if (i % 2 == 0) {
      const auto k = static_cast<std::size_t>(uni(rng) * static_cast<double>(model_cloud.size()));
      const Eigen::Vector3d off = Eigen::Vector3d::Random() * 0.1 * uni(rng) * uni(rng);
      p = model_cloud.positions[k] + off.cast<float>();
      c = model_cloud.colours[k];
    } else {
      p = Eigen::Vector3f(static_cast<float>(-0.6 + 3.2 * uni(rng)),
                          static_cast<float>(-0.6 + 3.2 * uni(rng)),
                          static_cast<float>(-0.6 + 1.8 * uni(rng)));
      c = model_cloud.colours[static_cast<std::size_t>(i) % model_cloud.size()];
    }
    if (i % 3 == 0) {
      c = Rgb{static_cast<std::uint8_t>(channel(rng)), static_cast<std::uint8_t>(channel(rng)),
              static_cast<std::uint8_t>(channel(rng))};
    }
    out.push_back(p, c, i % 17 != 0);
  }
  out.push_back(Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0, 0), Rgb{1, 2, 3});
  return out;
}

// The query is float (offsets, principal axes, 1/lambda and half-widths rounded to 24
// bits, Eigen's vectorised exp to ~1 ulp); the reference double. A unit offset error of
// 1e-7 m against a 1 cm floor sigma is 1e-5 sigmas, so d^2 = 9 (3 sigmas, score 0.9999)
// moves by ~6e-5 and the score by far less; 1e-4 leaves room and still fails on any real
// mistake (a wrong axis, half-width or candidate changes scores by 1e-2 and more).
constexpr double kScoreTolerance = 1e-4;
// Candidates whose joint d^2 is this close (relatively) to the best may be chosen by
// the float query instead of the reference's best: a near-tie, not an error.
constexpr double kTie = 1e-4;

class QueryMatchesReference
    : public testing::TestWithParam<std::tuple<NeighbourCandidates, ScoreDistance>> {};

TEST_P(QueryMatchesReference, WithinFloatRounding) {
  std::mt19937 rng(21);
  const PointCloud cloud = scene(rng);
  NdtParams params;
  params.cell_size = 0.5;
  const NdtBuildResult built = build_colour_ndt(cloud, params);
  ASSERT_GT(built.stats.colour_splits, 0U);
  ASSERT_GT(built.stats.spatial_splits, 0U);
  const PointCloud pts = probes(rng, cloud);
  NdtQueryParams q;
  q.neighbours = std::get<0>(GetParam());
  q.distance = std::get<1>(GetParam());
  const NdtScores s = built.model.query(pts, q);

  std::size_t scored = 0, colour_scored = 0, mid_range = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!pts.positions[i].allFinite()) {
      EXPECT_EQ(s.spatial_status[i], ScoreStatus::kInvalidPoint);
      continue;
    }
    const Rgb* c = pts.is_coloured(i) ? &pts.colours[i] : nullptr;
    const Reference r = reference(built.model, pts.positions[i], c, q);
    if (!r.spatial_d2) {
      ASSERT_EQ(s.spatial_status[i], ScoreStatus::kNoModel) << i;
      ASSERT_TRUE(std::isnan(s.spatial[i]));
      continue;
    }
    ASSERT_EQ(s.spatial_status[i], ScoreStatus::kScored) << i;
    const double want = score_of(*r.spatial_d2);
    worst = std::max(worst, std::abs(static_cast<double>(s.spatial[i]) - want));
    ASSERT_NEAR(s.spatial[i], want, kScoreTolerance) << i << " d2 " << *r.spatial_d2;
    ++scored;
    mid_range += want > 0.05 && want < 0.95 ? 1U : 0U;
    if (c == nullptr) {
      ASSERT_EQ(s.colour_status[i], ScoreStatus::kNotColoured) << i;
      continue;
    }
    if (r.joint.empty()) {
      ASSERT_EQ(s.colour_status[i], ScoreStatus::kNoColourModel) << i;
      continue;
    }
    ASSERT_EQ(s.colour_status[i], ScoreStatus::kScored) << i;
    const double best = std::min_element(r.joint.begin(), r.joint.end())->first;
    bool matched = false;
    for (const auto& [joint, dc] : r.joint) {
      if (joint <= best * (1.0 + kTie) + 1e-12 &&
          std::abs(static_cast<double>(s.colour[i]) - score_of(dc)) <= kScoreTolerance) {
        matched = true;
      }
    }
    ASSERT_TRUE(matched) << i << " colour " << s.colour[i] << " best joint " << best;
    ++colour_scored;
  }
  // The probes must exercise the interesting range, not only 0 and 1.
  EXPECT_GT(scored, 10000U);
  EXPECT_GT(colour_scored, 7000U);
  EXPECT_GT(mid_range, 200U);
  std::ostringstream worst_text;
  worst_text << std::scientific << worst;
  RecordProperty("worst_spatial_error", worst_text.str());
}

INSTANTIATE_TEST_SUITE_P(
    AllModes, QueryMatchesReference,
    testing::Combine(testing::Values(NeighbourCandidates::kOwnCell,
                                     NeighbourCandidates::kNearCorner, NeighbourCandidates::kAll),
                     testing::Values(ScoreDistance::kOutsideSupport, ScoreDistance::kMahalanobis)));

}  // namespace
}  // namespace patrol
