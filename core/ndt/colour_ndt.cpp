// The Colour 3D-NDT query (paper Sec. V): per-point spatial and colour difference scores.

#include "core/ndt/colour_ndt.hpp"

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bit>
#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <utility>

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;
using ndt_detail::in_key_range;
using ndt_detail::pack;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// The query scores a batch of points against one Gaussian at a time, one point per SIMD
// lane, through Eigen's packet layer (the primitives its own vectorised expressions are
// made of: SSE, AVX or NEON as the build targets, scalar otherwise).
namespace ei = Eigen::internal;
using Packet = ei::packet_traits<float>::type;
constexpr int kLanes = ei::packet_traits<float>::size;
constexpr auto kLaneCount = static_cast<std::size_t>(kLanes);
using Lanes = std::array<float, kLaneCount>;

// One side (spatial or colour) of a Gaussian in the form the query wants: the mean, the
// principal axes as rows (ascending eigenvalues), 1/eigenvalue, the support along each
// principal axis (see ScoreDistance) and, spatially, the box along the model's axes
// around the Gaussian's points. Stored as consecutive floats, which the kernel
// broadcasts: repeating each value across the SIMD width would save the broadcast but
// make the tables 4-8x larger (576 bytes per Gaussian with SSE), which costs more in
// cache misses and, on every build, in page faults on the fresh memory.
enum Value : std::size_t {
  kMean = 0,        // 3 values
  kAxes = 3,        // 9 values, row-major
  kInvLambda = 12,  // 3 values
  kLow = 15,        // 3 values: the support along the principal axes, from the mean
  kHigh = 18,       // 3 values
  kColourValues = 21,
  kPointsLow = 21,   // 3 values: spatial only, the box along x, y, z around the points,
  kPointsHigh = 24,  // 3 values   from the mean
  kSpatialValues = 27,
};
constexpr std::size_t kStride = kSpatialValues;       // floats per spatial component
constexpr std::size_t kColourStride = kColourValues;  // floats per colour component

template <std::size_t kN>
void append(const std::array<float, kN>& v, std::vector<float>& out) {
  out.insert(out.end(), v.begin(), v.end());
}

// The second-moment half-width sqrt(6 s^2) along each principal axis, s^2 = lambda -
// raised: the variance beyond what the build raised small eigenvalues to, the noise floor
// or, on large cells, lambda_max / max_eigenvalue_ratio (regularise() in ndt_build.cpp);
// neither is extent. sqrt(6) s holds a uniform rectangle of that variance in any
// orientation (sqrt(3) s along its own axes), and reaches up to 1.4x past its edge.
Eigen::Vector3d second_moment_half_width(const Eigen::Vector3d& lambda, double floor_variance,
                                         double max_ratio) {
  const double raised = std::max(floor_variance, lambda.maxCoeff() / max_ratio);
  return (6.0 * (lambda.array() - raised).max(0.0)).sqrt().matrix();
}

// The values every component's query form starts with: mean, axes, 1 / eigenvalues and
// the support along the axes.
void put_axes(const Eigen::Vector3f& mean, const Eigen::Matrix3f& axes,
              const Eigen::Vector3f& inv_lambda, const Eigen::Vector3f& low,
              const Eigen::Vector3f& high, float* v) {
  for (int k = 0; k < 3; ++k) {
    const auto u = static_cast<std::size_t>(k);
    v[kMean + u] = mean[k];
    v[kInvLambda + u] = inv_lambda[k];
    v[kLow + u] = low[k];
    v[kHigh + u] = high[k];
    for (int l = 0; l < 3; ++l) v[kAxes + 3 * u + static_cast<std::size_t>(l)] = axes(k, l);
  }
}

// The spatial query form of a Gaussian.
void append_spatial(const SpatialSupport& s, std::vector<float>& out) {
  std::array<float, kSpatialValues> v{};
  put_axes(s.mean, s.axes, s.inv_lambda, s.low, s.high, v.data());
  for (std::size_t k = 0; k < 3; ++k) {
    v[kPointsLow + k] = s.box_low[static_cast<int>(k)];
    v[kPointsHigh + k] = s.box_high[static_cast<int>(k)];
  }
  append(v, out);
}

// The colour query form of a Gaussian: where no surface has an edge, the support is the
// second-moment width (colour_distance makes an ellipsoid of it).
void append_colour(const ColourSupport& s, std::vector<float>& out) {
  std::array<float, kColourValues> v{};
  put_axes(s.mean, s.axes, s.inv_lambda, -s.half_width, s.half_width, v.data());
  append(v, out);
}

// Per cell with Gaussians, kCellValues floats: an axis-aligned box holding the support
// of every spatial Gaussian of the cell, and 1 / the largest spatial eigenvalue among them.
enum CellValue : std::size_t {
  kBoxLow = 0,   // 3 values
  kBoxHigh = 3,  // 3 values
  kInvLambdaMax = 6,
  kCellValues = 7,
};
constexpr std::size_t kCellStride = kCellValues;

}  // namespace

// Not inlined: one copy of the code, so that the build and the query, which call it in
// different translation units, get the same bits (contraction of a*b+c into a fused
// multiply-add may differ between inlined copies).
[[gnu::noinline]] PrincipalAxes principal_axes(const Eigen::Matrix3f& covariance) {
  // Decomposed in double: the thin axis of a plane is ~1e-4 of the others. The closed
  // form for 3x3 is ~10x faster than the iterative solver and, in double, accurate to
  // far below the noise floor.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(covariance.cast<double>());
  return {es.eigenvalues(), es.eigenvectors()};
}

SpatialSupport spatial_support(const NdtGaussian& g, const NdtParams& params) {
  // The axes the build measured the extents along (principal_axes, the same bits).
  const PrincipalAxes pa = principal_axes(g.covariance);
  const Eigen::Vector3d w =
      second_moment_half_width(pa.lambda, params.spatial_noise_sigma * params.spatial_noise_sigma,
                               params.max_eigenvalue_ratio);
  // Where the reference had points: the measured interval of the projections along each
  // axis, which ends at a rectangle's edge and, across two layers t apart, spans t/2
  // either side. It holds the reference points' own noise too (their extremes reach 3-4
  // sigma across a wall of thousands of points), which the second-moment width takes off
  // with the floor: each bounds the surface, so the support is the part inside both.
  Eigen::Vector3d lo = (-w).cwiseMax(g.extent_low.cast<double>());
  Eigen::Vector3d hi = w.cwiseMin(g.extent_high.cast<double>());
  // Across (the smallest axis), where a surface's spread is range noise and the scatter
  // between reference scans, not extent: only the part of the spread that is not
  // Gaussian (NdtGaussian::across_half_width) is.
  lo[0] = std::max(lo[0], -static_cast<double>(g.across_half_width));
  hi[0] = std::min(hi[0], static_cast<double>(g.across_half_width));
  SpatialSupport s;
  s.mean = g.mean;
  s.axes = pa.axes.transpose().cast<float>();
  s.lambda = pa.lambda.cast<float>();
  s.inv_lambda = pa.lambda.cwiseInverse().cast<float>();
  s.low = lo.cast<float>();
  s.high = hi.cast<float>();
  s.box_low = g.box_low;
  s.box_high = g.box_high;
  return s;
}

double spatial_support_margin(const NdtParams& params, const NdtQueryParams& query) {
  return query.distance == ScoreDistance::kOutsideSupport
             ? query.spatial_tolerance * params.spatial_noise_sigma
             : 0.0;
}

ColourSupport colour_support(const NdtGaussian& g, const NdtParams& params) {
  const PrincipalAxes pa = principal_axes(g.colour_covariance);
  const Eigen::Vector3d w =
      second_moment_half_width(pa.lambda, params.colour_noise_sigma * params.colour_noise_sigma,
                               params.max_eigenvalue_ratio);
  return {g.colour_mean, pa.axes.transpose().cast<float>(), pa.lambda.cwiseInverse().cast<float>(),
          w.cast<float>()};
}

double colour_support_margin(const NdtParams& params, const NdtQueryParams& query) {
  return query.distance == ScoreDistance::kOutsideSupport
             ? query.colour_tolerance * params.colour_noise_sigma
             : 0.0;
}

bool ColourSupport::holds(const Eigen::Vector3f& c, float margin) const {
  const Eigen::Vector3f y = axes * (c - mean);
  const Eigen::Vector3f semi =
      std::numbers::sqrt3_v<float> * (half_width.array() + margin).matrix();
  float r2 = 0.0F;
  for (int k = 0; k < 3; ++k) {
    if (semi[k] > 0.0F) {
      r2 += (y[k] / semi[k]) * (y[k] / semi[k]);
    } else if (y[k] != 0.0F) {
      return false;
    }
  }
  return r2 <= 1.0F;
}

Eigen::Vector3f SpatialSupport::beyond_axes(const Eigen::Vector3f& p, float margin) const {
  const Eigen::Vector3f y = local(p);
  return ((y - high).cwiseMax(low - y).array() - margin).max(0.0F).matrix();
}

Eigen::Vector3f SpatialSupport::beyond_box(const Eigen::Vector3f& p, float margin) const {
  const Eigen::Vector3f d = p - mean;
  return ((d - box_high).cwiseMax(box_low - d).array() - margin).max(0.0F).matrix();
}

bool SpatialSupport::holds(const Eigen::Vector3f& p, float margin) const {
  return beyond_axes(p, margin).isZero(0.0F) && beyond_box(p, margin).isZero(0.0F);
}

float SpatialSupport::distance2(const Eigen::Vector3f& p, float margin) const {
  const Eigen::Vector3f u = beyond_axes(p, margin);
  return std::max(u.cwiseAbs2().dot(inv_lambda),
                  beyond_box(p, margin).squaredNorm() * inv_lambda[2]);
}

float SpatialSupport::gap2(const Eigen::Vector3f& p, float margin) const {
  return std::max(beyond_axes(p, margin).squaredNorm(), beyond_box(p, margin).squaredNorm());
}

void NdtScores::resize(std::size_t n) {
  spatial.resize(n, kNaN);
  colour.resize(n, kNaN);
  spatial_status.resize(n, ScoreStatus::kNoModel);
  colour_status.resize(n, ScoreStatus::kNoModel);
}

ColourNdt::ColourNdt(const NdtParams& params, std::vector<NdtGaussian> gaussians)
    : params_(params),
      gaussians_(std::move(gaussians)),
      inv_cell_size_(static_cast<float>(1.0 / params.cell_size)) {
  spatial_lanes_.reserve(gaussians_.size() * kStride);
  colour_lanes_.reserve(gaussians_.size() * kColourStride);
  coloured_.resize(gaussians_.size(), 0);
  // Cells: the Gaussians of one cell are consecutive.
  std::size_t cells = 0;
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    cells += i == 0 || !(gaussians_[i].cell == gaussians_[i - 1].cell) ? 1U : 0U;
  }
  cells_ = FlatCellMap<CellRange>(cells);
  cell_bounds_.reserve(cells * kCellStride);
  Eigen::AlignedBox3d box;
  float inv_lambda_max = kInf;
  const auto close_cell = [&] {
    // Widened by a micrometre and a part in 1e6 of the coordinates, so that float
    // rounding cannot make the box smaller than what it must hold.
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(1e-6) +
                                   1e-6 * box.min().cwiseAbs().cwiseMax(box.max().cwiseAbs());
    const Eigen::Vector3d lo = box.min() - margin;
    const Eigen::Vector3d hi = box.max() + margin;
    std::array<float, kCellValues> v{};
    for (std::size_t k = 0; k < 3; ++k) {
      v[kBoxLow + k] = static_cast<float>(lo[static_cast<int>(k)]);
      v[kBoxHigh + k] = static_cast<float>(hi[static_cast<int>(k)]);
    }
    // The smallest of the kernel's own factors (SpatialSupport::inv_lambda), rounded down
    // so that the bound stays a bound.
    v[kInvLambdaMax] = std::nextafter(inv_lambda_max, 0.0F);
    append(v, cell_bounds_);
  };
  // Within a cell, the query form holds the Gaussians by descending point count: the
  // query stops once every point of a batch is explained (score_batch), and the
  // Gaussian of most points is the likeliest to explain them. A fixed order, so a
  // point's scores still depend on nothing but the point.
  std::vector<std::uint32_t> lane_order(gaussians_.size());
  std::iota(lane_order.begin(), lane_order.end(), 0U);
  for (std::size_t first = 0; first < gaussians_.size();) {
    std::size_t last = first + 1;
    while (last < gaussians_.size() && gaussians_[last].cell == gaussians_[first].cell) ++last;
    std::stable_sort(lane_order.begin() + static_cast<std::ptrdiff_t>(first),
                     lane_order.begin() + static_cast<std::ptrdiff_t>(last),
                     [this](std::uint32_t a, std::uint32_t b) {
                       return gaussians_[a].point_count > gaussians_[b].point_count;
                     });
    first = last;
  }
  bool inserted = false;
  CellRange* range = nullptr;
  for (std::size_t i = 0; i < gaussians_.size(); ++i) {
    // Lane i holds Gaussian lane_order[i], of the same cell as Gaussian i.
    const NdtGaussian& g = gaussians_[lane_order[i]];
    if (range == nullptr || !(g.cell == gaussians_[i - 1].cell)) {
      if (range != nullptr) close_cell();
      const auto id = static_cast<std::uint32_t>(cells_.size());
      range = &cells_.find_or_insert(pack(g.cell), CellRange{static_cast<std::uint32_t>(i), 0, id},
                                     inserted);
      assert(inserted);  // the order of gaussians() keeps a cell's Gaussians together
      box.setEmpty();
      inv_lambda_max = kInf;
    }
    ++range->count;
    const SpatialSupport support = spatial_support(g, params_);
    append_spatial(support, spatial_lanes_);
    // The support lies in the box around the points (SpatialSupport::distance2).
    const Eigen::Vector3d m = g.mean.cast<double>();
    box.extend(m + support.box_low.cast<double>());
    box.extend(m + support.box_high.cast<double>());
    inv_lambda_max = std::min(inv_lambda_max, support.inv_lambda[2]);
    if (g.has_colour()) {
      append_colour(colour_support(g, params_), colour_lanes_);
      coloured_[i] = 1;
      has_colour_ = true;
    } else {
      colour_lanes_.insert(colour_lanes_.end(), kColourStride, 0.0F);
    }
  }
  if (range != nullptr) close_cell();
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

EIGEN_STRONG_INLINE Packet at(const float* component, std::size_t value) {
  return ei::pset1<Packet>(component[value]);
}

// One term of the squared distance of ScoreDistance per lane, along principal axis k,
// for the offsets (dx, dy, dz) from the component's mean: of the Mahalanobis distance
// (Eq. 6, 7), or with kSupport of the part of the offset beyond the support half-width
// widened by `margin` (NdtQueryParams::spatial_tolerance or colour_tolerance).
template <bool kSupport>
EIGEN_STRONG_INLINE Packet term(const float* c, std::size_t k, const Packet& dx, const Packet& dy,
                                const Packet& dz, const Packet& margin) {
  const Packet y =
      ei::padd(ei::padd(ei::pmul(at(c, kAxes + 3 * k), dx), ei::pmul(at(c, kAxes + 3 * k + 1), dy)),
               ei::pmul(at(c, kAxes + 3 * k + 2), dz));
  Packet u = y;
  if constexpr (kSupport) {
    const Packet beyond = ei::pmax(ei::psub(y, at(c, kHigh + k)), ei::psub(at(c, kLow + k), y));
    u = ei::pmax(ei::psub(beyond, margin), ei::pzero(y));
  }
  return ei::pmul(ei::pmul(u, u), at(c, kInvLambda + k));
}

// With kSupport, the spatial d^2 is also at least that of the part of the offset outside
// the box around the Gaussian's points (kPointsLow..kPointsHigh, widened by `margin`), taken
// along the largest principal axis (1 / lambda_max): that part is no longer than the
// offset from the point to the support, whose d^2 is at least its length^2 / lambda_max.
// So d^2 = max(support along the principal axes, this) stays a lower bound of the
// distance to where the reference had points, exact where the principal box is the
// tighter, and a square patch whose principal axes came out at 45 deg (equal in-plane
// eigenvalues) still ends at its edges.
template <bool kSupport>
EIGEN_STRONG_INLINE Packet box_term(const float* c, const Packet& dx, const Packet& dy,
                                    const Packet& dz, const Packet& margin) {
  if constexpr (!kSupport) {
    return ei::pzero(dx);
  } else {
    const auto outside = [&](const Packet& d, std::size_t axis) {
      const Packet beyond =
          ei::pmax(ei::psub(d, at(c, kPointsHigh + axis)), ei::psub(at(c, kPointsLow + axis), d));
      const Packet e = ei::pmax(ei::psub(beyond, margin), ei::pzero(d));
      return ei::pmul(e, e);
    };
    return ei::pmul(ei::padd(ei::padd(outside(dx, 0), outside(dy, 1)), outside(dz, 2)),
                    at(c, kInvLambda + 2));
  }
}

// The colour d^2 (Eq. 7). With kSupport, of the part of the offset outside the ellipsoid
// through the corners of the box of half-widths (second-moment half-width + `margin`)
// along the principal axes, i.e. of semi-axes sqrt(3) times those: along the ray from
// the mean, the offset y is inside for r = |y / semi-axes| <= 1 and otherwise (1 - 1/r)
// of it lies outside, whose d^2 is (1 - 1/r)^2 y^T C^-1 y. Unlike the box, the ellipsoid
// does not depend on the basis where eigenvalues are equal (a colour covariance raised to
// the floor, 9 I, has arbitrary axes), and it holds every colour the box held.
template <bool kSupport>
EIGEN_STRONG_INLINE Packet colour_distance(const float* c, const Packet& dr, const Packet& dg,
                                           const Packet& db, const Packet& margin) {
  Packet m2 = ei::pzero(dr);
  Packet r2 = ei::pzero(dr);
  for (std::size_t k = 0; k < 3; ++k) {
    const Packet y = ei::padd(
        ei::padd(ei::pmul(at(c, kAxes + 3 * k), dr), ei::pmul(at(c, kAxes + 3 * k + 1), dg)),
        ei::pmul(at(c, kAxes + 3 * k + 2), db));
    const Packet y2 = ei::pmul(y, y);
    m2 = ei::padd(m2, ei::pmul(y2, at(c, kInvLambda + k)));
    if constexpr (kSupport) {
      // A semi-axis of 0 (no extent, no tolerance) leaves only the mean; 1e-6 RGB units
      // keep (y / a)^2 finite for any colour offset (<= 255 * sqrt(3)).
      const Packet a = ei::pmax(ei::pmul(ei::padd(at(c, kHigh + k), margin),
                                         ei::pset1<Packet>(std::numbers::sqrt3_v<float>)),
                                ei::pset1<Packet>(1e-6F));
      const Packet q = ei::pdiv(y, a);
      r2 = ei::padd(r2, ei::pmul(q, q));
    }
  }
  if constexpr (!kSupport) {
    return m2;
  } else {
    // Inside (r <= 1) the factor is 0; r^2 is raised to 1 there, so that the square root
    // never sees 0 (Eigen's fast psqrt is x * rsqrt(x)).
    const Packet one = ei::pset1<Packet>(1.0F);
    const Packet f = ei::psub(one, ei::pdiv(one, ei::psqrt(ei::pmax(r2, one))));
    return ei::pmul(ei::pmul(f, f), m2);
  }
}

// Score = 1 - exp(-d^2) (Eq. 6 as printed is the likelihood of being explained); 1 for
// d^2 = inf. In float, near 0 the score has steps of 6e-8 (1 - exp rounds there), far
// below any threshold; -expm1(-d^2) would be exact but costs 5x Eigen's vectorised exp.
// d^2 = 0 in every lane (every point within the support: most points of an unchanged
// scene) gives exactly 0 without the exp, as the exp would (pexp(-0) is exactly 1).
EIGEN_STRONG_INLINE Packet score_of(const Packet& d2) {
  const Packet zero = ei::pzero(d2);
  if (!ei::predux_any(ei::pcmp_lt(zero, d2))) return zero;
  return ei::psub(ei::pset1<Packet>(1.0F), ei::pexp(ei::pnegate(d2)));
}

}  // namespace

// One packet of query points in structure-of-arrays form. Lanes whose `active` is 0 are
// not scored (a lane past the end of the range, or a point of another cell than the one
// the packet is scored against this time): they hold finite values, and the kernel
// treats them as already explained, so they never keep a candidate from being skipped.
struct ColourNdt::Batch {
  alignas(sizeof(Packet)) Lanes x{};
  alignas(sizeof(Packet)) Lanes y{};
  alignas(sizeof(Packet)) Lanes z{};
  alignas(sizeof(Packet)) Lanes r{};
  alignas(sizeof(Packet)) Lanes g{};
  alignas(sizeof(Packet)) Lanes b{};
  alignas(sizeof(Packet)) Lanes coloured{};       ///< 1 where the point has a colour, else 0
  alignas(sizeof(Packet)) Lanes active{};         ///< 1 where the lane is scored, else 0
  alignas(sizeof(Packet)) Lanes spatial_score{};  ///< out: from the best d_s^2
  alignas(
      sizeof(Packet)) Lanes colour_d2{};  ///< out: d_c^2 of the best joint candidate, inf if none
  alignas(sizeof(Packet)) Lanes colour_score{};  ///< out: from colour_d2

  NdtPointScore result(std::size_t k) const {
    NdtPointScore s{spatial_score[k], kNaN, ScoreStatus::kScored, ScoreStatus::kScored};
    if (coloured[k] == 0.0F) {
      s.colour_status = ScoreStatus::kNotColoured;
    } else if (colour_d2[k] == kInf) {
      s.colour_status = ScoreStatus::kNoColourModel;
    } else {
      s.colour = colour_score[k];
    }
    return s;
  }
};

void ColourNdt::gather(const CellIndex& cell, int corner, NeighbourCandidates mode,
                       Candidates& out) const {
  out.count = 0;
  out.cell = cell;
  out.corner = corner;
  out.mode = mode;
  out.complete = mode == NeighbourCandidates::kOwnCell;
  // Own cell first: it usually fits best, and its bound prunes the rest.
  if (in_key_range(cell)) {
    const CellRange* r = cells_.find(pack(cell));
    if (r != nullptr) out.ranges[static_cast<std::size_t>(out.count++)] = *r;
  }
  if (out.count == 0) complete(out);
}

void ColourNdt::complete(Candidates& out) const {
  if (out.complete) return;
  out.complete = true;
  const auto add = [&](int dx, int dy, int dz) {
    const CellIndex n{out.cell.x + dx, out.cell.y + dy, out.cell.z + dz};
    if (!in_key_range(n)) return;
    const CellRange* r = cells_.find(pack(n));
    if (r != nullptr) out.ranges[static_cast<std::size_t>(out.count++)] = *r;
  };
  if (out.mode == NeighbourCandidates::kAll) {
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          if (dx != 0 || dy != 0 || dz != 0) add(dx, dy, dz);
        }
      }
    }
  } else if (out.mode == NeighbourCandidates::kNearCorner) {
    const int sx = (out.corner & 1) != 0 ? 1 : -1;
    const int sy = (out.corner & 2) != 0 ? 1 : -1;
    const int sz = (out.corner & 4) != 0 ? 1 : -1;
    for (int k = 1; k < 8; ++k) {
      add((k & 1) != 0 ? sx : 0, (k & 2) != 0 ? sy : 0, (k & 4) != 0 ? sz : 0);
    }
  }
}

void ColourNdt::score_batch(Batch& batch, Candidates& cand, const NdtQueryParams& q) const {
  assert(cand.count > 0);
  if (q.distance == ScoreDistance::kOutsideSupport) {
    score_batch<true>(batch, cand, static_cast<float>(spatial_support_margin(params_, q)),
                      static_cast<float>(colour_support_margin(params_, q)));
  } else {
    score_batch<false>(batch, cand, 0.0F, 0.0F);
  }
}

template <bool kSupport>
void ColourNdt::score_batch(Batch& batch, Candidates& cand, float spatial_margin,
                            float colour_margin) const {
  const Packet inf = ei::pset1<Packet>(kInf);
  const Packet ms = ei::pset1<Packet>(spatial_margin);
  const Packet mc = ei::pset1<Packet>(colour_margin);
  // The margin widens the support along principal axes: the box along the world axes
  // by up to sqrt(3) times as much.
  const Packet box_margin = ei::pset1<Packet>(std::sqrt(3.0F) * spatial_margin);
  const Packet zero = ei::pzero(inf);
  const Packet x = ei::pload<Packet>(batch.x.data());
  const Packet y = ei::pload<Packet>(batch.y.data());
  const Packet z = ei::pload<Packet>(batch.z.data());
  const Packet r = ei::pload<Packet>(batch.r.data());
  const Packet g = ei::pload<Packet>(batch.g.data());
  const Packet b = ei::pload<Packet>(batch.b.data());
  const Packet active = ei::pcmp_lt(zero, ei::pload<Packet>(batch.active.data()));
  // Lanes whose colour is scored: an active coloured point and a model with colour
  // statistics.
  const Packet want =
      has_colour_ ? ei::pand(active, ei::pcmp_lt(zero, ei::pload<Packet>(batch.coloured.data())))
                  : zero;
  const bool any_colour = ei::predux_any(want);
  // Sec. V-A: the best-fitting sub-cell (largest exp(-d^2), i.e. smallest d^2) decides
  // the spatial score. Sec. V-B pairs the colour statistics with "the selected cell";
  // we select the sub-cell that best explains position and colour together (smallest
  // d_s^2 + d_c^2, the product of Eq. 6 and 7). Picking by position alone fails after a
  // colour split (Sec. IV-C): its sub-cells overlap in space (a striped floor gives two
  // identical spatial Gaussians), and a coin flip between them would flag half of an
  // unchanged floor as a colour change.
  //
  // A candidate can only change a lane's result if its d_s^2 is below the lane's bound:
  // the best d_s^2, or where colour is scored the best d_s^2 + d_c^2 (>= it). d_s^2 is
  // summed from the largest principal axis down; each partial sum is a lower bound (the
  // other terms are >= 0, and float rounding is monotone), and when it reaches the bound
  // in every lane the candidate is skipped. Skipping it changes nothing in any lane: in a
  // lane that cannot use it, its d_s^2 is >= the bound and leaves the minimum and the
  // selection alone. So each lane's result depends on its point alone, whatever batch
  // it is in.
  //
  // Once the bound is 0 in every lane (each point lies within the support, widened by
  // the tolerance, of a Gaussian that also explains its colour: most points of an
  // unchanged scene), no candidate can change anything, and the rest are not looked at.
  // An inactive lane starts with the bound 0, as if already explained: it takes no
  // candidate and keeps none from being skipped (its results are not used).
  Packet best_spatial = ei::pselect(active, inf, zero);
  Packet best_joint = inf;
  Packet best_colour = inf;
  const auto settled = [&] {
    const Packet bound = ei::pselect(want, ei::pmax(best_joint, best_spatial), best_spatial);
    return !ei::predux_any(ei::pcmp_lt(zero, bound));
  };
  for (int k = 0;; ++k) {
    if (k == cand.count) {
      // The neighbours' candidates are looked up only now, and only if needed: a
      // settled batch would not look at them anyway.
      if (cand.complete || settled()) break;
      complete(cand);
      if (k == cand.count) break;
    }
    if (k > 0 && settled()) break;
    const CellRange range = cand.ranges[static_cast<std::size_t>(k)];
    // A neighbour cell first as a whole: if a lane is delta away from the box around
    // the supports of its Gaussians, each of them has d_s^2 >= delta^2 / lambda_max.
    // Lanes that this rules out ignore the cell (`open` masks them), the others use it.
    Packet open = ei::ptrue(inf);
    if (k > 0) {
      const float* cb = cell_bounds_.data() + range.bound * kCellStride;
      const auto outside = [&](const Packet& p, std::size_t axis) {
        const Packet beyond =
            ei::pmax(ei::psub(at(cb, kBoxLow + axis), p), ei::psub(p, at(cb, kBoxHigh + axis)));
        const Packet e = ei::pmax(ei::psub(beyond, box_margin), ei::pzero(p));
        return ei::pmul(e, e);
      };
      const Packet delta2 = ei::padd(ei::padd(outside(x, 0), outside(y, 1)), outside(z, 2));
      const Packet bound = ei::pselect(want, ei::pmax(best_joint, best_spatial), best_spatial);
      open = ei::pcmp_lt(ei::pmul(delta2, at(cb, kInvLambdaMax)), bound);
      if (!ei::predux_any(open)) continue;
    }
    for (std::uint32_t j = range.first; j < range.first + range.count; ++j) {
      const float* s = spatial_lanes_.data() + j * kStride;
      const Packet dx = ei::psub(x, at(s, kMean));
      const Packet dy = ei::psub(y, at(s, kMean + 1));
      const Packet dz = ei::psub(z, at(s, kMean + 2));
      Packet ds = ei::pselect(open, term<kSupport>(s, 2, dx, dy, dz, ms), inf);
      const Packet bound = ei::pselect(want, ei::pmax(best_joint, best_spatial), best_spatial);
      if (!ei::predux_any(ei::pcmp_lt(ds, bound))) continue;
      ds = ei::padd(ds, term<kSupport>(s, 1, dx, dy, dz, ms));
      if (!ei::predux_any(ei::pcmp_lt(ds, bound))) continue;
      ds = ei::padd(ds, term<kSupport>(s, 0, dx, dy, dz, ms));
      ds = ei::pmax(ds, box_term<kSupport>(s, dx, dy, dz, ms));
      best_spatial = ei::pmin(best_spatial, ds);
      // Colour only where it can win: d_c^2 >= 0, so d_s^2 alone must beat the best sum.
      if (!any_colour || coloured_[j] == 0) {
        if (settled()) break;
        continue;
      }
      if (!ei::predux_any(ei::pand(want, ei::pcmp_lt(ds, best_joint)))) continue;
      const float* c = colour_lanes_.data() + j * kColourStride;
      const Packet dr = ei::psub(r, at(c, kMean));
      const Packet dg = ei::psub(g, at(c, kMean + 1));
      const Packet db = ei::psub(b, at(c, kMean + 2));
      const Packet dc = colour_distance<kSupport>(c, dr, dg, db, mc);
      const Packet joint = ei::padd(ds, dc);
      const Packet better = ei::pand(want, ei::pcmp_lt(joint, best_joint));
      best_joint = ei::pselect(better, joint, best_joint);
      best_colour = ei::pselect(better, dc, best_colour);
      if (settled()) break;
    }
  }
  ei::pstore(batch.spatial_score.data(), score_of(best_spatial));
  ei::pstore(batch.colour_d2.data(), best_colour);
  if (any_colour) ei::pstore(batch.colour_score.data(), score_of(best_colour));
}

namespace {

// The cells of points in structure-of-arrays form, one packet at a time: per point the
// cell's integer coordinates as floats (exact: |q| < 2^20 < 2^24), the corner (bit k set
// when the point is in the upper half of its cell along axis k; 0 unless asked for,
// NeighbourCandidates::kNearCorner) and 1 where the point has a cell (finite and within
// the grid's key range), else 0.
struct CellLanes {
  float* x;
  float* y;
  float* z;
  float* corner;
  float* valid;
};

// Locates the packet of points at px, py, pz (kLanes each, aligned) into `out` at the
// same offset.
[[gnu::always_inline]] inline void locate(const float* px, const float* py, const float* pz,
                                          float inv_cell_size, bool by_corner, const CellLanes& out,
                                          std::size_t offset) {
  const Packet inv = ei::pset1<Packet>(inv_cell_size);
  const Packet limit = ei::pset1<Packet>(static_cast<float>(ndt_detail::kCellLimit));
  const Packet one = ei::pset1<Packet>(1.0F);
  const Packet qx = ei::pmul(ei::pload<Packet>(px), inv);
  const Packet qy = ei::pmul(ei::pload<Packet>(py), inv);
  const Packet qz = ei::pmul(ei::pload<Packet>(pz), inv);
  // Also false for NaN: every comparison with NaN is false.
  const Packet valid =
      ei::pand(ei::pand(ei::pcmp_lt(ei::pabs(qx), limit), ei::pcmp_lt(ei::pabs(qy), limit)),
               ei::pcmp_lt(ei::pabs(qz), limit));
  const Packet fx = ei::pfloor(qx);
  const Packet fy = ei::pfloor(qy);
  const Packet fz = ei::pfloor(qz);
  Packet corner = ei::pzero(one);
  if (by_corner) {
    const Packet half = ei::pset1<Packet>(0.5F);
    // q - floor(q) is exact in float, so this is the half the point is in.
    const auto upper = [&](const Packet& q, const Packet& f, float bit) {
      return ei::pand(ei::pcmp_le(half, ei::psub(q, f)), ei::pset1<Packet>(bit));
    };
    corner = ei::padd(ei::padd(upper(qx, fx, 1.0F), upper(qy, fy, 2.0F)), upper(qz, fz, 4.0F));
  }
  ei::pstore(out.x + offset, fx);
  ei::pstore(out.y + offset, fy);
  ei::pstore(out.z + offset, fz);
  ei::pstore(out.corner + offset, corner);
  ei::pstore(out.valid + offset, ei::pand(valid, one));
}

CellIndex cell_at(const CellLanes& c, std::size_t k) {
  return {static_cast<std::int32_t>(c.x[k]), static_cast<std::int32_t>(c.y[k]),
          static_cast<std::int32_t>(c.z[k])};
}

}  // namespace

NdtPointScore ColourNdt::score(const Eigen::Vector3f& p, const Rgb* colour,
                               const NdtQueryParams& q) const {
  if (!p.allFinite()) {
    return {kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint};
  }
  // The packet kernel with one lane active, so that a point scores bit for bit as in
  // query().
  Batch batch;
  batch.x[0] = p.x();
  batch.y[0] = p.y();
  batch.z[0] = p.z();
  alignas(sizeof(Packet)) std::array<Lanes, 5> located{};
  const CellLanes cells{located[0].data(), located[1].data(), located[2].data(), located[3].data(),
                        located[4].data()};
  locate(batch.x.data(), batch.y.data(), batch.z.data(), inv_cell_size_,
         q.neighbours == NeighbourCandidates::kNearCorner, cells, 0);
  if (cells.valid[0] == 0.0F) return {};
  Candidates cand;
  gather(cell_at(cells, 0), static_cast<int>(cells.corner[0]), q.neighbours, cand);
  if (cand.count == 0) return {};
  batch.active[0] = 1.0F;
  if (colour != nullptr) {
    batch.coloured[0] = 1.0F;
    batch.r[0] = colour->r;
    batch.g[0] = colour->g;
    batch.b[0] = colour->b;
  }
  score_batch(batch, cand, q);
  return batch.result(0);
}

void ColourNdt::query(const PointCloud& cloud, std::size_t first, std::size_t last,
                      const NdtQueryParams& q, NdtScores& out) const {
  assert(first <= last && last <= cloud.size() && out.size() == cloud.size());
  const bool coloured = cloud.has_colour();
  // r, g, b are only read when the model has colour (score_batch, `want`).
  const bool with_rgb = coloured && has_colour_;
  const bool by_corner = q.neighbours == NeighbourCandidates::kNearCorner;
  const auto write = [&out](std::size_t i, const NdtPointScore& s) {
    out.spatial[i] = s.spatial;
    out.colour[i] = s.colour;
    out.spatial_status[i] = s.spatial_status;
    out.colour_status[i] = s.colour_status;
  };
  // The points go through in chunks of kChunk. A chunk's points are located a packet at
  // a time, grouped by cell (and corner) with a counting sort, and each group is scored
  // against its cell's candidates kLanes points at a time: a cell is looked up once per
  // chunk, not per point, and the packets are full however the points alternate between
  // cells (a floor at z = 0 does with range noise, and so does every wall on a cell
  // border). The candidates of the last few cells are kept across chunks, with the
  // neighbours score_batch looked up. Which points share a packet does not change any
  // point's scores (score_batch).
  // 1024: about 60 KB of stack for the chunk's arrays; on the bench room a chunk of 256
  // gave groups of 13 points on average and ~15% less throughput with split+colour (more
  // partly filled packets and cell look-ups).
  constexpr std::size_t kChunk = 1024;
  static_assert(kChunk % kLaneCount == 0 && kChunk < 0xFFFF, "whole packets, 16-bit indices");
  constexpr std::size_t kTable = 2 * kChunk;  // open addressing, at most half full
  constexpr std::uint16_t kFree = 0xFFFF;
  struct Cached {
    std::uint64_t key = ndt_detail::kEmptyKey;
    int corner = 0;
    Candidates candidates;
  };
  constexpr std::size_t kCached = 8;
  std::array<Cached, kCached> cache;
  std::size_t victim = 0;
  const auto candidates_of = [&](std::uint64_t key, const CellIndex& cell,
                                 int corner) -> Candidates& {
    for (Cached& c : cache) {
      if (c.key == key && c.corner == corner) return c.candidates;
    }
    Cached& c = cache[victim];  // a new location replaces the oldest
    victim = (victim + 1) % kCached;
    c.key = key;
    c.corner = corner;
    gather(cell, corner, q.neighbours, c.candidates);
    return c.candidates;
  };
  // Per chunk: positions and cells in structure-of-arrays form, each point's group, and
  // per group its key, corner, first point, size and place in `order`.
  alignas(sizeof(Packet)) std::array<float, kChunk> px{};
  alignas(sizeof(Packet)) std::array<float, kChunk> py{};
  alignas(sizeof(Packet)) std::array<float, kChunk> pz{};
  alignas(sizeof(Packet)) std::array<float, kChunk> cx{};
  alignas(sizeof(Packet)) std::array<float, kChunk> cy{};
  alignas(sizeof(Packet)) std::array<float, kChunk> cz{};
  alignas(sizeof(Packet)) std::array<float, kChunk> cc{};
  alignas(sizeof(Packet)) std::array<float, kChunk> cv{};
  const CellLanes cells{cx.data(), cy.data(), cz.data(), cc.data(), cv.data()};
  std::array<std::uint16_t, kChunk> group{};
  std::array<std::uint16_t, kChunk> order{};
  std::array<std::uint64_t, kChunk> group_key{};
  std::array<std::uint16_t, kChunk> group_lead{};
  std::array<std::uint16_t, kChunk> group_size{};
  std::array<std::uint16_t, kChunk> group_end{};
  std::array<std::uint16_t, kTable> table{};
  Batch batch;
  for (std::size_t base = first; base < last; base += kChunk) {
    const std::size_t n = std::min(kChunk, last - base);
    // Lanes past the end of the chunk repeat its last point.
    const std::size_t padded = (n + kLaneCount - 1) / kLaneCount * kLaneCount;
    for (std::size_t k = 0; k < padded; ++k) {
      const Eigen::Vector3f& p = cloud.positions[base + std::min(k, n - 1)];
      px[k] = p.x();
      py[k] = p.y();
      pz[k] = p.z();
    }
    for (std::size_t k = 0; k < padded; k += kLaneCount) {
      locate(px.data() + k, py.data() + k, pz.data() + k, inv_cell_size_, by_corner, cells, k);
    }
    // Groups: the table maps a key (and corner) to its group, for this chunk only.
    table.fill(kFree);
    std::size_t groups = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (cv[k] == 0.0F) [[unlikely]] {
        // Which of the two it was is only asked of the rare point without a cell.
        if (cloud.positions[base + k].allFinite()) {
          write(base + k, {});
        } else {
          write(base + k, {kNaN, kNaN, ScoreStatus::kInvalidPoint, ScoreStatus::kInvalidPoint});
        }
        group[k] = kFree;
        continue;
      }
      const std::uint64_t key = pack(cell_at(cells, k));
      const std::uint64_t corner = static_cast<std::uint64_t>(cc[k]);
      std::size_t slot = static_cast<std::size_t>(
          ((key ^ (corner << 61)) * 0x9E3779B97F4A7C15ULL) >> (64 - std::countr_zero(kTable)));
      for (;; slot = (slot + 1) % kTable) {
        const std::uint16_t g = table[slot];
        if (g == kFree) {
          table[slot] = static_cast<std::uint16_t>(groups);
          group_key[groups] = key;
          group_lead[groups] = static_cast<std::uint16_t>(k);
          group_size[groups] = 0;
          group[k] = static_cast<std::uint16_t>(groups++);
          break;
        }
        if (group_key[g] == key && cc[group_lead[g]] == cc[k]) {
          group[k] = g;
          break;
        }
      }
      ++group_size[group[k]];
    }
    // Counting sort: each group's points together, in cloud order.
    std::uint16_t end = 0;
    for (std::size_t g = 0; g < groups; ++g) {
      end = static_cast<std::uint16_t>(end + group_size[g]);
      group_end[g] = end;
    }
    for (std::size_t k = n; k-- > 0;) {
      if (group[k] != kFree) order[--group_end[group[k]]] = static_cast<std::uint16_t>(k);
    }
    // group_end now holds each group's start.
    for (std::size_t g = 0; g < groups; ++g) {
      const std::size_t lead = group_lead[g];
      const std::size_t start = group_end[g];
      const std::size_t stop = start + group_size[g];
      Candidates& cand =
          candidates_of(group_key[g], cell_at(cells, lead), static_cast<int>(cc[lead]));
      if (cand.count == 0) {
        for (std::size_t j = start; j < stop; ++j) write(base + order[j], {});
        continue;
      }
      for (std::size_t j = start; j < stop; j += kLaneCount) {
        const std::size_t m = std::min(kLaneCount, stop - j);
        for (std::size_t k = 0; k < kLaneCount; ++k) {
          // Lanes past the group's end repeat its first point, inactive.
          const std::size_t c = k < m ? order[j + k] : order[start];
          batch.x[k] = px[c];
          batch.y[k] = py[c];
          batch.z[k] = pz[c];
          batch.active[k] = k < m ? 1.0F : 0.0F;
          if (coloured) {
            const std::size_t i = base + c;
            const bool valid = cloud.colour_valid[i] != 0;
            batch.coloured[k] = valid ? 1.0F : 0.0F;
            if (with_rgb) {
              const Rgb& rgb = cloud.colours[i];
              batch.r[k] = valid ? rgb.r : 0.0F;
              batch.g[k] = valid ? rgb.g : 0.0F;
              batch.b[k] = valid ? rgb.b : 0.0F;
            }
          }
        }
        score_batch(batch, cand, q);
        for (std::size_t k = 0; k < m; ++k) write(base + order[j + k], batch.result(k));
      }
    }
  }
}

NdtScores ColourNdt::query(const PointCloud& cloud, const NdtQueryParams& q) const {
  NdtScores out;
  out.resize(cloud.size());
  query(cloud, 0, cloud.size(), q, out);
  return out;
}

}  // namespace patrol
