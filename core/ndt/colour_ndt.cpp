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
  // Decomposed in double: the thin axis of a plane is ~1e-4 of the others.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov.cast<double>());
  const Eigen::Vector3d lambda = es.eigenvalues();
  Component c;
  c.mean = mean;
  c.axes = es.eigenvectors().transpose().cast<float>();
  c.inv_lambda = lambda.cwiseInverse().cast<float>();
  // Support half-width (ScoreDistance::kOutsideSupport) from the variance beyond the
  // noise floor, s^2 = lambda - floor^2 (the floor is noise, not extent). A uniform
  // interval has half-width sqrt(3) s, but when two eigenvalues are (nearly) equal their
  // eigenvectors are arbitrary: a square patch's axes may come out at 45 deg, and its
  // corners, sqrt(6) s from the centre, would poke out of a sqrt(3) s box. sqrt(6) s
  // covers a uniform rectangle of any in-plane orientation, at the price of reaching up
  // to 1.4x beyond a rectangle's true edge (inside a neighbour cell's own support).
  c.half_width = (6.0 * (lambda.array() - floor_variance).max(0.0)).sqrt().matrix().cast<float>();
  return c;
}

ColourNdt::ColourNdt(const NdtParams& params, std::vector<NdtGaussian> gaussians)
    : params_(params),
      gaussians_(std::move(gaussians)),
      inv_cell_size_(static_cast<float>(1.0 / params.cell_size)) {
  const double spatial_floor = params_.spatial_noise_sigma * params_.spatial_noise_sigma;
  const double colour_floor = params_.colour_noise_sigma * params_.colour_noise_sigma;
  query_gaussians_.reserve(gaussians_.size());
  for (const NdtGaussian& g : gaussians_) {
    QueryGaussian qg;
    qg.spatial = make_component(g.mean, g.covariance, spatial_floor);
    if (g.has_colour()) {
      qg.colour = make_component(g.colour_mean, g.colour_covariance, colour_floor);
      qg.has_colour = true;
      has_colour_ = true;
    }
    query_gaussians_.push_back(qg);
  }

  // Cells: the Gaussians of one cell are consecutive.
  std::vector<std::pair<CellIndex, CellRange>> cells;
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    if (i == 0 || !(gaussians_[i].cell == gaussians_[i - 1].cell)) {
      cells.push_back({gaussians_[i].cell, CellRange{static_cast<std::uint32_t>(i), 0}});
    }
    ++cells.back().second.count;
  }
  cell_count_ = cells.size();
  cells_ = FlatCellMap<CellRange>(cells.size());
  bool inserted = false;
  for (const auto& [cell, range] : cells) cells_.find_or_insert(pack(cell), range, inserted);

  // Query cells: every cell with Gaussians and its 26 neighbours, each with its candidate
  // list precomputed, so that a query with neighbours costs one lookup, not 27.
  std::vector<CellIndex> halo;
  FlatCellMap<std::uint32_t> halo_index(27 * cells.size());
  for (const auto& entry : cells) {
    const CellIndex& c = entry.first;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const CellIndex n{c.x + dx, c.y + dy, c.z + dz};
          if (!in_key_range(n)) continue;
          halo_index.find_or_insert(pack(n), static_cast<std::uint32_t>(halo.size()), inserted);
          if (inserted) halo.push_back(n);
        }
      }
    }
  }
  query_cells_ = FlatCellMap<QueryCell>(halo.size());
  const auto append = [&](const CellIndex& n) {
    if (!in_key_range(n)) return;
    const CellRange* r = cells_.find(pack(n));
    if (r == nullptr) return;
    for (std::uint32_t k = 0; k < r->count; ++k) candidates_.push_back(r->first + k);
  };
  for (const CellIndex& c : halo) {
    QueryCell qc;
    qc.offset = static_cast<std::uint32_t>(candidates_.size());
    append(c);
    qc.own = static_cast<std::uint32_t>(candidates_.size()) - qc.offset;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          if (dx != 0 || dy != 0 || dz != 0) append(CellIndex{c.x + dx, c.y + dy, c.z + dz});
        }
      }
    }
    qc.all = static_cast<std::uint32_t>(candidates_.size()) - qc.offset;
    query_cells_.find_or_insert(pack(c), qc, inserted);
  }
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
float distance_sq(const Component& c, const Eigen::Vector3f& x, float support) {
  const Eigen::Vector3f y = c.axes * (x - c.mean);
  const Eigen::Vector3f u = (y.cwiseAbs() - support * c.half_width).cwiseMax(0.0F);
  return u.cwiseProduct(u).dot(c.inv_lambda);
}

}  // namespace

const ColourNdt::QueryCell* ColourNdt::find_query_cell(const Eigen::Vector3f& p) const {
  const std::optional<CellIndex> c = cell_of(p);
  return c ? query_cells_.find(pack(*c)) : nullptr;
}

NdtPointScore ColourNdt::score_in(const Eigen::Vector3f& p, const Rgb* colour,
                                  const QueryCell* cell, const NdtQueryParams& q) const {
  NdtPointScore s{kNaN, kNaN, ScoreStatus::kNoModel, ScoreStatus::kNoModel};
  const std::uint32_t n = cell == nullptr ? 0 : (q.neighbour_candidates ? cell->all : cell->own);
  if (n == 0) return s;

  const float support = q.distance == ScoreDistance::kOutsideSupport ? 1.0F : 0.0F;
  const bool want_colour = colour != nullptr && has_colour_;
  const Eigen::Vector3f c =
      want_colour ? Eigen::Vector3f(colour->r, colour->g, colour->b) : Eigen::Vector3f::Zero();
  // Sec. V-A: the best-fitting sub-cell (largest exp(-d^2), i.e. smallest d^2) decides
  // the spatial score. Sec. V-B pairs the colour statistics with "the selected cell";
  // we select the sub-cell that best explains position and colour together (smallest
  // d_s^2 + d_c^2, the product of Eq. 6 and 7). Picking by position alone fails after a
  // colour split (Sec. IV-C): its sub-cells overlap in space (a striped floor gives two
  // identical spatial Gaussians), and a coin flip between them would flag half of an
  // unchanged floor as a colour change. Since d_c^2 >= 0, a candidate whose d_s^2 alone
  // exceeds the best sum cannot win and its colour is not evaluated.
  float best_spatial = kInf;
  float best_joint = kInf;
  float best_colour = kInf;
  const std::uint32_t* ids = candidates_.data() + cell->offset;
  for (std::uint32_t k = 0; k < n; ++k) {
    const QueryGaussian& g = query_gaussians_[ids[k]];
    const float ds = distance_sq(g.spatial, p, support);
    best_spatial = std::min(best_spatial, ds);
    if (want_colour && g.has_colour && ds < best_joint) {
      const float dc = distance_sq(g.colour, c, support);
      if (ds + dc < best_joint) {
        best_joint = ds + dc;
        best_colour = dc;
      }
    }
  }
  // Score = 1 - exp(-d^2): Eq. 6 as printed is the likelihood of being explained.
  s.spatial = -std::expm1(-best_spatial);
  s.spatial_status = ScoreStatus::kScored;
  if (colour == nullptr) {
    s.colour_status = ScoreStatus::kNotColoured;
  } else if (best_colour == kInf) {
    s.colour_status = ScoreStatus::kNoColourModel;
  } else {
    s.colour = -std::expm1(-best_colour);
    s.colour_status = ScoreStatus::kScored;
  }
  return s;
}

NdtPointScore ColourNdt::score(const Eigen::Vector3f& p, const Rgb* colour,
                               const NdtQueryParams& q) const {
  if (!p.allFinite()) {
    return {kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint};
  }
  return score_in(p, colour, find_query_cell(p), q);
}

void ColourNdt::query(const PointCloud& cloud, std::size_t first, std::size_t last,
                      const NdtQueryParams& q, NdtScores& out) const {
  assert(first <= last && last <= cloud.size() && out.size() == cloud.size());
  const bool coloured = cloud.has_colour();
  // Consecutive scan points mostly share a cell: look it up once for the run.
  std::optional<CellIndex> last_cell;
  const QueryCell* cell = nullptr;
  for (std::size_t i = first; i < last; ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    NdtPointScore s{kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint};
    if (p.allFinite()) {
      const std::optional<CellIndex> c = cell_of(p);
      if (c != last_cell) {
        cell = c ? query_cells_.find(pack(*c)) : nullptr;
        last_cell = c;
      }
      const Rgb* colour = coloured && cloud.colour_valid[i] != 0 ? &cloud.colours[i] : nullptr;
      s = score_in(p, colour, cell, q);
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
