#include "core/ndt/colour_ndt.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <utility>

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;
using ndt_detail::in_key_range;
using ndt_detail::pack;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

}  // namespace

void NdtScores::resize(std::size_t n) {
  spatial.resize(n, kNaN);
  colour.resize(n, kNaN);
  spatial_status.resize(n, ScoreStatus::kNoModel);
  colour_status.resize(n, ScoreStatus::kNoModel);
}

ColourNdt::Component ColourNdt::make_component(const Eigen::Vector3f& mean,
                                               const Eigen::Matrix3f& cov, double floor_variance) {
  // Decomposed in double: the thin axis of a plane is ~1e-4 of the others. The closed
  // form for 3x3 is ~10x faster than the iterative solver and, in double, accurate to
  // far below the noise floor.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov.cast<double>());
  const Eigen::Vector3d lambda = es.eigenvalues();
  Component c;
  c.mean << mean, 0.0F;
  c.axes.setZero();
  c.axes.topLeftCorner<3, 3>() = es.eigenvectors().transpose().cast<float>();
  c.inv_lambda << lambda.cwiseInverse().cast<float>(), 0.0F;
  // Support half-width (ScoreDistance::kOutsideSupport) from the variance beyond the
  // noise floor, s^2 = lambda - floor^2 (the floor is noise, not extent). A uniform
  // interval has half-width sqrt(3) s, but when two eigenvalues are (nearly) equal their
  // eigenvectors are arbitrary: a square patch's axes may come out at 45 deg, and its
  // corners, sqrt(6) s from the centre, would poke out of a sqrt(3) s box. sqrt(6) s
  // covers a uniform rectangle of any in-plane orientation, at the price of reaching up
  // to 1.4x beyond a rectangle's true edge (inside a neighbour cell's own support).
  const Eigen::Vector3f h =
      (6.0 * (lambda.array() - floor_variance).max(0.0)).sqrt().matrix().cast<float>();
  c.half_width << h, 0.0F;
  c.reach = h.norm();
  c.sqrt_lambda_max = static_cast<float>(std::sqrt(lambda.maxCoeff()));
  return c;
}

ColourNdt::ColourNdt(const NdtParams& params, std::vector<NdtGaussian> gaussians)
    : params_(params),
      gaussians_(std::move(gaussians)),
      inv_cell_size_(static_cast<float>(1.0 / params.cell_size)) {
  const double spatial_floor = params_.spatial_noise_sigma * params_.spatial_noise_sigma;
  const double colour_floor = params_.colour_noise_sigma * params_.colour_noise_sigma;
  spatial_.reserve(gaussians_.size());
  colour_.resize(gaussians_.size());
  coloured_.resize(gaussians_.size(), 0);
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    const NdtGaussian& g = gaussians_[i];
    spatial_.push_back(make_component(g.mean, g.covariance, spatial_floor));
    if (g.has_colour()) {
      colour_[i] = make_component(g.colour_mean, g.colour_covariance, colour_floor);
      coloured_[i] = 1;
      has_colour_ = true;
    }
  }
  // Cells: the Gaussians of one cell are consecutive.
  std::size_t cells = 0;
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    cells += i == 0 || !(gaussians_[i].cell == gaussians_[i - 1].cell) ? 1U : 0U;
  }
  cells_ = FlatCellMap<CellRange>(cells);
  bool inserted = false;
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    CellRange& r = cells_.find_or_insert(pack(gaussians_[i].cell),
                                         CellRange{static_cast<std::uint32_t>(i), 0}, inserted);
    ++r.count;
  }
  cell_count_ = cells_.size();
}

std::optional<CellIndex> ColourNdt::cell_of(const Eigen::Vector3f& p) const {
  return ndt_detail::cell_of(p, inv_cell_size_);
}

std::span<const NdtGaussian> ColourNdt::gaussians_in(const CellIndex& cell) const {
  if (!in_key_range(cell)) return {};
  const CellRange* r = cells_.find(pack(cell));
  if (r == nullptr) return {};
  return std::span<const NdtGaussian>(gaussians_).subspan(r->first, r->count);
}

std::optional<Eigen::AlignedBox3f> ColourNdt::bounds() const {
  if (gaussians_.empty()) return std::nullopt;
  Eigen::AlignedBox3f box;
  const auto s = static_cast<float>(params_.cell_size);
  for (const NdtGaussian& g : gaussians_) {
    const Eigen::Vector3f lo(static_cast<float>(g.cell.x), static_cast<float>(g.cell.y),
                             static_cast<float>(g.cell.z));
    box.extend(lo * s);
    box.extend((lo + Eigen::Vector3f::Ones()) * s);
  }
  return box;
}

namespace {

// The squared distance of ScoreDistance: `support` 0 gives the Mahalanobis distance
// (Eq. 6, 7), 1 discounts the support half-width along each principal axis.
template <typename Component>
[[gnu::always_inline]] inline float distance_sq(const Component& c, const Eigen::Vector4f& d,
                                                float support) {
  const Eigen::Vector4f y = c.axes * d;
  const Eigen::Vector4f u = (y.cwiseAbs() - support * c.half_width).cwiseMax(0.0F);
  return u.cwiseProduct(u).dot(c.inv_lambda);
}

}  // namespace

void ColourNdt::gather(const CellIndex& cell, int corner, NeighbourCandidates mode,
                       Candidates& out) const {
  out.count = 0;
  const auto add = [&](int dx, int dy, int dz) {
    const CellIndex n{cell.x + dx, cell.y + dy, cell.z + dz};
    if (!in_key_range(n)) return;
    const CellRange* r = cells_.find(pack(n));
    if (r != nullptr) out.ranges[static_cast<std::size_t>(out.count++)] = *r;
  };
  add(0, 0, 0);  // own cell first: it usually fits best and prunes the colour work
  if (mode == NeighbourCandidates::kAll) {
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          if (dx != 0 || dy != 0 || dz != 0) add(dx, dy, dz);
        }
      }
    }
  } else if (mode == NeighbourCandidates::kNearCorner) {
    const int sx = (corner & 1) != 0 ? 1 : -1;
    const int sy = (corner & 2) != 0 ? 1 : -1;
    const int sz = (corner & 4) != 0 ? 1 : -1;
    for (int k = 1; k < 8; ++k)
      add((k & 1) != 0 ? sx : 0, (k & 2) != 0 ? sy : 0, (k & 4) != 0 ? sz : 0);
  }
}

NdtPointScore ColourNdt::score_in(const Eigen::Vector3f& p, const Rgb* colour,
                                  const Candidates& cand, const NdtQueryParams& q) const {
  NdtPointScore s{kNaN, kNaN, ScoreStatus::kNoModel, ScoreStatus::kNoModel};
  if (cand.count == 0) return s;

  const float support = q.distance == ScoreDistance::kOutsideSupport ? 1.0F : 0.0F;
  const bool want_colour = colour != nullptr && has_colour_;
  const Eigen::Vector4f x(p.x(), p.y(), p.z(), 0.0F);
  const Eigen::Vector4f c = want_colour ? Eigen::Vector4f(colour->r, colour->g, colour->b, 0.0F)
                                        : Eigen::Vector4f::Zero();
  // Sec. V-A: the best-fitting sub-cell (largest exp(-d^2), i.e. smallest d^2) decides
  // the spatial score. Sec. V-B pairs the colour statistics with "the selected cell";
  // we select the sub-cell that best explains position and colour together (smallest
  // d_s^2 + d_c^2, the product of Eq. 6 and 7). Picking by position alone fails after a
  // colour split (Sec. IV-C): its sub-cells overlap in space (a striped floor gives two
  // identical spatial Gaussians), and a coin flip between them would flag half of an
  // unchanged floor as a colour change. Since d_c^2 >= 0, a candidate whose d_s^2 alone
  // exceeds the best sum cannot win and its colour is not evaluated.
  //
  // A candidate only matters if its d_s^2 beats `bound` (best_joint >= best_spatial when
  // colour is wanted). Since d_s^2 >= (|x - mu| - reach)^2 / lambda_max, a candidate
  // farther than reach + sqrt(bound lambda_max) is skipped exactly, without its matrix.
  float best_spatial = kInf;
  float best_joint = kInf;
  float best_colour = kInf;
  float sqrt_bound = kInf;
  for (int r = 0; r < cand.count; ++r) {
    const CellRange range = cand.ranges[static_cast<std::size_t>(r)];
    for (std::uint32_t j = range.first; j < range.first + range.count; ++j) {
      const Component& g = spatial_[j];
      const Eigen::Vector4f d = x - g.mean;
      const float t = support * g.reach + sqrt_bound * g.sqrt_lambda_max;
      if (d.squaredNorm() > t * t) continue;
      const float ds = distance_sq(g, d, support);
      best_spatial = std::min(best_spatial, ds);
      if (want_colour && ds < best_joint && coloured_[j] != 0) {
        const float dc = distance_sq(colour_[j], c - colour_[j].mean, support);
        if (ds + dc < best_joint) {
          best_joint = ds + dc;
          best_colour = dc;
        }
      }
      sqrt_bound =
          std::sqrt(want_colour && has_colour_ ? std::max(best_joint, best_spatial) : best_spatial);
    }
  }
  // Score = 1 - exp(-d^2): Eq. 6 as printed is the likelihood of being explained.
  s.spatial = 1.0F - std::exp(-best_spatial);
  s.spatial_status = ScoreStatus::kScored;
  if (colour == nullptr) {
    s.colour_status = ScoreStatus::kNotColoured;
  } else if (best_colour == kInf) {
    s.colour_status = ScoreStatus::kNoColourModel;
  } else {
    s.colour = 1.0F - std::exp(-best_colour);
    s.colour_status = ScoreStatus::kScored;
  }
  return s;
}

namespace {

// The cell of a finite point and which half of it the point is in along each axis.
struct Location {
  CellIndex cell;
  int corner = 0;
  bool valid = false;
};

[[gnu::always_inline]] inline Location locate(const Eigen::Vector3f& p, float inv_cell_size) {
  const Eigen::Vector3f q = p * inv_cell_size;
  constexpr auto kLimit = static_cast<float>(ndt_detail::kCellLimit);
  Location l;
  if (!(std::abs(q.x()) < kLimit && std::abs(q.y()) < kLimit && std::abs(q.z()) < kLimit)) {
    return l;
  }
  const Eigen::Vector3f f(std::floor(q.x()), std::floor(q.y()), std::floor(q.z()));
  l.cell = {static_cast<std::int32_t>(f.x()), static_cast<std::int32_t>(f.y()),
            static_cast<std::int32_t>(f.z())};
  const Eigen::Vector3f frac = q - f;
  l.corner = (frac.x() >= 0.5F ? 1 : 0) | (frac.y() >= 0.5F ? 2 : 0) | (frac.z() >= 0.5F ? 4 : 0);
  l.valid = true;
  return l;
}

}  // namespace

NdtPointScore ColourNdt::score(const Eigen::Vector3f& p, const Rgb* colour,
                               const NdtQueryParams& q) const {
  if (!p.allFinite()) {
    return {kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint};
  }
  Candidates cand;
  const Location l = locate(p, inv_cell_size_);
  if (l.valid) gather(l.cell, l.corner, q.neighbours, cand);
  return score_in(p, colour, cand, q);
}

void ColourNdt::query(const PointCloud& cloud, std::size_t first, std::size_t last,
                      const NdtQueryParams& q, NdtScores& out) const {
  assert(first <= last && last <= cloud.size() && out.size() == cloud.size());
  const bool coloured = cloud.has_colour();
  const bool by_corner = q.neighbours == NeighbourCandidates::kNearCorner;
  // Consecutive scan points mostly share a cell (and corner): gather its candidates once
  // for the run.
  Candidates cand;
  Location last_location;
  for (std::size_t i = first; i < last; ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    NdtPointScore s{kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint};
    if (p.allFinite()) {
      Location l = locate(p, inv_cell_size_);
      if (!by_corner) l.corner = 0;
      if (!l.valid) {
        cand.count = 0;
      } else if (!last_location.valid || !(l.cell == last_location.cell) ||
                 l.corner != last_location.corner) {
        gather(l.cell, l.corner, q.neighbours, cand);
      }
      last_location = l;
      const Rgb* colour = coloured && cloud.colour_valid[i] != 0 ? &cloud.colours[i] : nullptr;
      s = score_in(p, colour, cand, q);
    }
    out.spatial[i] = s.spatial;
    out.colour[i] = s.colour;
    out.spatial_status[i] = s.spatial_status;
    out.colour_status[i] = s.colour_status;
  }
}

NdtScores ColourNdt::query(const PointCloud& cloud, const NdtQueryParams& q) const {
  NdtScores out;
  out.resize(cloud.size());
  query(cloud, 0, cloud.size(), q, out);
  return out;
}

}  // namespace patrol
