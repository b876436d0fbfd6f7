// Building the Colour 3D-NDT (paper Sec. IV): grid cells, Gaussians (Eq. 2, 3), adaptive
// spatial (Sec. IV-A, Eq. 4, 5) and colour (Sec. IV-C) splitting, regularisation.

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <numbers>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/ndt/colour_ndt.hpp"

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;

Eigen::Vector3d colour_of(Rgb c) { return {c.r * 1.0, c.g * 1.0, c.b * 1.0}; }

// The covariance with its eigenvalues raised to `floor_variance` and to
// lambda_max / max_ratio, and made exactly symmetric (the stored form is its upper
// triangle). Why: a planar patch has a (near-)zero eigenvalue and a 5-point cell is
// rank-deficient, so C^-1 in Eq. 6 does not exist; the floor is the sensor noise, below
// which no deviation is measurable, and the ratio cap keeps the float inverse well
// conditioned on large cells where the floor is tiny against the extent.
Eigen::Matrix3f regularise(const Eigen::Matrix3d& cov, double floor_variance, double max_ratio) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(cov);  // closed form: ~10x faster than iterating, ample in double
  Eigen::Vector3d lambda = es.eigenvalues().cwiseMax(floor_variance);
  lambda = lambda.cwiseMax(lambda.maxCoeff() / max_ratio);
  const Eigen::Matrix3d r = es.eigenvectors() * lambda.asDiagonal() * es.eigenvectors().transpose();
  // Not r = 0.5 * (r + r^T) in place: Eigen would read r^T while writing r.
  const Eigen::Matrix3d symmetric = 0.5 * (r + r.transpose());
  return symmetric.cast<float>();
}

// The Eq. 4 volume (spatial) or the largest eigenvalue (colour), read as a variance or a
// deviation per SplitCriterion. Eigenvalues of a sample covariance are >= 0 up to
// rounding; |.| as in Eq. 4; sqrt(|l1 l2 l3|) = sqrt|l1| sqrt|l2| sqrt|l3|.
double volume(const Eigen::Matrix3d& cov, SplitCriterion c) {
  const double v = std::abs(cov.determinant());  // = |l1 l2 l3|
  return c == SplitCriterion::kVariance ? v : std::sqrt(v);
}
double largest(const Eigen::Vector3d& lambda, SplitCriterion c) {
  const double a = lambda.cwiseAbs().maxCoeff();
  return c == SplitCriterion::kVariance ? a : std::sqrt(a);
}

// Count, sum and sums of products (upper triangle xx xy xz yy yz zz) of 3-vectors: what
// the mean and unbiased covariance (Eq. 2, 3) need, in one pass. Scalars, since this runs
// once per point and dominates the build.
template <typename T>
struct MomentSums {
  std::uint64_t n = 0;
  std::array<T, 3> s{};
  std::array<T, 6> ss{};

  void add(T a, T b, T c) {
    ++n;
    s[0] += a;
    s[1] += b;
    s[2] += c;
    ss[0] += a * a;
    ss[1] += a * b;
    ss[2] += a * c;
    ss[3] += b * b;
    ss[4] += b * c;
    ss[5] += c * c;
  }
  // Field-wise this + o, or this - o.
  MomentSums combined(const MomentSums& o, bool subtract) const {
    MomentSums d = *this;
    const auto f = [subtract](auto& into, auto v) { into = subtract ? into - v : into + v; };
    f(d.n, o.n);
    for (std::size_t k = 0; k < 3; ++k) f(d.s[k], o.s[k]);
    for (std::size_t k = 0; k < 6; ++k) f(d.ss[k], o.ss[k]);
    return d;
  }
  // Mean and covariance (Eq. 2, 3); n must be > 0.
  Eigen::Vector3d mean() const {
    return Eigen::Vector3d(static_cast<double>(s[0]), static_cast<double>(s[1]),
                           static_cast<double>(s[2])) /
           static_cast<double>(n);
  }
  Eigen::Matrix3d covariance(const Eigen::Vector3d& m) const {
    if (n < 2) return Eigen::Matrix3d::Zero();
    const auto d = [](T v) { return static_cast<double>(v); };
    Eigen::Matrix3d c;
    c << d(ss[0]), d(ss[1]), d(ss[2]), d(ss[1]), d(ss[3]), d(ss[4]), d(ss[2]), d(ss[4]), d(ss[5]);
    const auto nd = static_cast<double>(n);
    return (c - nd * m * m.transpose()) / (nd - 1);
  }
};

// The sums of a (sub-)cell: positions relative to the cell's corner, in double, and the
// colours of its coloured points. Relative to the corner the one-pass form loses nothing:
// offsets are below a cell, and the normal variance of a wall, ~1e-5 m^2, is far above
// the double rounding of their squares (~1e-17 m^2). Colours are 8-bit integers: their
// sums are exact in 64 bits.
struct Sums {
  MomentSums<double> position;
  MomentSums<std::uint64_t> colour;

  void add(const Eigen::Vector3f& p, const Eigen::Vector3d& corner) {
    position.add(static_cast<double>(p.x()) - corner.x(), static_cast<double>(p.y()) - corner.y(),
                 static_cast<double>(p.z()) - corner.z());
  }
  void add(Rgb c) { colour.add(c.r, c.g, c.b); }
  Sums minus(const Sums& o) const {
    return {position.combined(o.position, true), colour.combined(o.colour, true)};
  }
  void add(const Sums& o) {
    position = position.combined(o.position, false);
    colour = colour.combined(o.colour, false);
  }
};

// Mean and unbiased covariance (Eq. 2, 3) of the positions, and of the colours of the
// coloured points, of one (sub-)cell.
struct Moments {
  std::size_t count = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();  // model frame
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  std::size_t colour_count = 0;
  Eigen::Vector3d colour_mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d colour_cov = Eigen::Matrix3d::Zero();
};

Moments moments_of(const Sums& t, const Eigen::Vector3d& corner) {
  Moments m;
  m.count = static_cast<std::size_t>(t.position.n);
  if (m.count == 0) return m;
  const Eigen::Vector3d mean = t.position.mean();
  m.mean = corner + mean;
  m.cov = t.position.covariance(mean);
  m.colour_count = static_cast<std::size_t>(t.colour.n);
  if (m.colour_count == 0) return m;
  m.colour_mean = t.colour.mean();
  m.colour_cov = t.colour.covariance(m.colour_mean);
  return m;
}

// Fits the Gaussians of one grid cell (Sec. IV), splitting it adaptively (Sec. IV-A, C).
class CellFitter {
 public:
  CellFitter(const PointCloud& cloud, const NdtParams& params, bool use_colour,
             std::vector<NdtGaussian>& out, NdtBuildStats& stats)
      : cloud_(cloud), params_(params), use_colour_(use_colour), out_(out), stats_(stats) {}

  // Fits the points order[begin, end) of `cell`, whose sums are `t`, splitting recursively.
  void fit(std::uint32_t* begin, std::uint32_t* end, const CellIndex& cell,
           const Eigen::Vector3d& corner, const Sums& t, std::uint32_t depth) {
    const Moments m = moments_of(t, corner);
    const bool may_split = depth < params_.max_split_depth;
    const std::size_t min = params_.min_points;

    // Sec. IV-A: split where the ellipsoid is voluminous (Eq. 4), at the plane through the
    // mean orthogonal to the largest eigenvector (Eq. 5), each side refitted.
    if (wants_spatial_split(m)) {
      if (!may_split) {
        ++stats_.depth_limited;
      } else {
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
        es.computeDirect(m.cov);
        const Eigen::Vector3d e = es.eigenvectors().col(2);  // ascending order
        std::uint32_t* mid = std::partition(begin, end, [&](std::uint32_t i) {
          return e.dot(cloud_.positions[i].cast<double>() - m.mean) < 0.0;
        });
        // "until too few points": a side below min_points could not get a Gaussian.
        if (static_cast<std::size_t>(mid - begin) >= min &&
            static_cast<std::size_t>(end - mid) >= min) {
          ++stats_.spatial_splits;
          split(begin, mid, end, cell, corner, t, depth);
          return;
        }
      }
    }

    // Sec. IV-C: split in colour space when the largest colour eigenvalue is large, the
    // same way (plane through the colour mean orthogonal to its largest eigenvector).
    if (wants_colour_split(m) || !holds_own_colours(begin, end, m)) {
      if (!may_split) {
        ++stats_.depth_limited;
      } else if (colour_split(begin, end, m, t, cell, corner, depth)) {
        return;
      }
    }
    emit(begin, end, m, cell);
  }

  // The Gaussian of moments `m` of the points order[begin, end), regularised, with the
  // extents of its points.
  void emit(const std::uint32_t* begin, const std::uint32_t* end, const Moments& m,
            const CellIndex& cell) {
    NdtGaussian g;
    g.cell = cell;
    g.point_count = static_cast<std::uint32_t>(m.count);
    g.mean = m.mean.cast<float>();
    g.covariance = regularise(m.cov, params_.spatial_noise_sigma * params_.spatial_noise_sigma,
                              params_.max_eigenvalue_ratio);
    measure_extents(begin, end, g);
    if (use_colour_ && m.colour_count >= params_.min_points) {
      g.colour_point_count = static_cast<std::uint32_t>(m.colour_count);
      g.colour_mean = m.colour_mean.cast<float>();
      g.colour_covariance =
          regularise(m.colour_cov, params_.colour_noise_sigma * params_.colour_noise_sigma,
                     params_.max_eigenvalue_ratio);
      ++stats_.gaussians_with_colour;
    } else {
      g.colour_mean.setZero();
      g.colour_covariance.setZero();
    }
    stats_.used_points += m.count;
    out_.push_back(g);
  }

 private:
  // Where the reference had points (ScoreDistance::kOutsideSupport): the smallest and
  // largest offset of the Gaussian's points from its stored mean, along the principal
  // axes of its stored covariance (principal_axes(), which the query decomposes the same
  // bits with, so the axes are the query's even where eigenvalues are equal) and along
  // x, y, z. Rounded to float outwards.
  void measure_extents(const std::uint32_t* begin, const std::uint32_t* end, NdtGaussian& g) const {
    const PrincipalAxes pa = principal_axes(g.covariance);
    const Eigen::Matrix3d to_axes = pa.axes.transpose();
    const Eigen::Vector3d mean = g.mean.cast<double>();
    Eigen::Vector3d lo = Eigen::Vector3d::Zero();
    Eigen::Vector3d hi = Eigen::Vector3d::Zero();
    Eigen::Vector3d box_lo = Eigen::Vector3d::Zero();
    Eigen::Vector3d box_hi = Eigen::Vector3d::Zero();
    // Central moments along the smallest axis, about the points' own mean along it (the
    // stored mean is the float rounding of it).
    double sum = 0.0;
    for (const std::uint32_t* it = begin; it != end; ++it) {
      sum += to_axes.row(0).dot(cloud_.positions[*it].cast<double>() - mean);
    }
    const double n = static_cast<double>(end - begin);
    const double centre = sum / n;
    double m2 = 0.0;
    double m4 = 0.0;
    for (const std::uint32_t* it = begin; it != end; ++it) {
      const Eigen::Vector3d d = cloud_.positions[*it].cast<double>() - mean;
      const Eigen::Vector3d y = to_axes * d;
      const double a2 = (y[0] - centre) * (y[0] - centre);
      m2 += a2;
      m4 += a2 * a2;
      lo = lo.cwiseMin(y);
      hi = hi.cwiseMax(y);
      box_lo = box_lo.cwiseMin(d);
      box_hi = box_hi.cwiseMax(d);
    }
    const auto down = [](const Eigen::Vector3d& v) {
      Eigen::Vector3f f = v.cast<float>();
      for (int k = 0; k < 3; ++k) {
        if (static_cast<double>(f[k]) > v[k]) f[k] = std::nextafter(f[k], -1.0F);
      }
      return f;
    };
    const auto up = [](const Eigen::Vector3d& v) {
      Eigen::Vector3f f = v.cast<float>();
      for (int k = 0; k < 3; ++k) {
        if (static_cast<double>(f[k]) < v[k]) f[k] = std::nextafter(f[k], 1.0F);
      }
      return f;
    };
    m2 /= n;
    m4 /= n;
    // The excess kurtosis of a uniform extent is -1.2 (m4 = 1.8 s^4): with Gaussian
    // noise of any variance added, 3 m2^2 - m4 = 1.2 s^4. Two layers t apart (m4 = s^4)
    // give a larger estimate than their t/2, never a smaller one. Of pure Gaussian noise
    // the estimate 3 m2^2 - m4 has the standard error sqrt(24 / n) m2^2, and its fourth
    // root would make that a sizeable extent (half a sigma at n = 4000): only what
    // exceeds 2 standard errors is taken as extent, as the query's tolerance takes 2
    // noise sigmas.
    const double excess = 3.0 * m2 * m2 - m4 - 2.0 * std::sqrt(24.0 / n) * m2 * m2;
    const double s4 = std::max(excess, 0.0) / 1.2;
    g.across_half_width = static_cast<float>(std::sqrt(3.0) * std::sqrt(std::sqrt(s4)));
    g.extent_low = down(lo);
    g.extent_high = up(hi);
    g.box_low = down(box_lo);
    g.box_high = up(box_hi);
  }

  bool wants_spatial_split(const Moments& m) const {
    return params_.split && volume(m.cov, params_.split_criterion) > params_.split_threshold;
  }
  bool wants_colour_split(const Moments& m) const {
    if (!use_colour_ || !params_.colour_split || m.colour_count < params_.min_points) return false;
    // No eigenvalue of a symmetric matrix exceeds its Frobenius norm in magnitude: below
    // the threshold there, the answer is no without the eigensolver (most cells: camera
    // noise alone gives a norm of ~16 RGB^2 against 100 for a deviation of 10).
    const double bound = m.colour_cov.norm();
    const double t = params_.colour_split_threshold;
    if (params_.colour_split_criterion == SplitCriterion::kVariance ? bound <= t : bound <= t * t) {
      return false;
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(m.colour_cov, Eigen::EigenvaluesOnly);
    return largest(es.eigenvalues(), params_.colour_split_criterion) >
           params_.colour_split_threshold;
  }

  // Beyond the paper: a colour variance below the threshold can still hide a colour of
  // its own, a small group of returns far from the mean (an orange print in a white
  // poster: 1.6% of the returns at 70 RGB add a deviation of 8.9), which then no Gaussian
  // holds. At least min_points returns outside the colour support that the query would
  // give this Gaussian, by more than its noise allowance once more, are enough for one of
  // their own, so the cell is split. The second allowance keeps camera noise out: with
  // one, 0.7% of the returns of uniform paint (3 units of noise) lie outside; with two,
  // about 1e-9 of them.
  bool holds_own_colours(const std::uint32_t* begin, const std::uint32_t* end,
                         const Moments& m) const {
    if (!use_colour_ || !params_.colour_split || m.colour_count < params_.min_points) return true;
    const auto margin = static_cast<float>(2.0 * colour_support_margin(params_, params_.query));
    const Eigen::Vector3f mean = m.colour_mean.cast<float>();
    // The support holds the ball of radius sqrt(3) x margin around the mean whatever the
    // covariance: most cells have fewer than min_points returns beyond it, and need no
    // eigensolver (with one on every leaf the bench room's build was 11% slower; now 4-6%).
    const float inner = std::numbers::sqrt3_v<float> * margin;
    const auto beyond = [&](float radius2, const auto& outside) {
      std::size_t n = 0;
      for (const std::uint32_t* it = begin; it != end; ++it) {
        if (!coloured(*it)) continue;
        const Rgb q = cloud_.colours[*it];
        const Eigen::Vector3f c(q.r, q.g, q.b);
        if ((c - mean).squaredNorm() > radius2 && outside(c) && ++n >= params_.min_points) {
          return true;
        }
      }
      return false;
    };
    if (!beyond(inner * inner, [](const Eigen::Vector3f&) { return true; })) return true;
    NdtGaussian g;
    g.colour_mean = mean;
    g.colour_covariance =
        regularise(m.colour_cov, params_.colour_noise_sigma * params_.colour_noise_sigma,
                   params_.max_eigenvalue_ratio);
    const ColourSupport support = colour_support(g, params_);
    const float smallest = std::numbers::sqrt3_v<float> * (support.half_width.minCoeff() + margin);
    return !beyond(smallest * smallest,
                   [&](const Eigen::Vector3f& c) { return !support.holds(c, margin); });
  }

  bool coloured(std::uint32_t i) const { return use_colour_ && cloud_.colour_valid[i] != 0; }

  Sums sums(const std::uint32_t* begin, const std::uint32_t* end,
            const Eigen::Vector3d& corner) const {
    Sums t;
    for (const std::uint32_t* it = begin; it != end; ++it) {
      t.add(cloud_.positions[*it], corner);
      if (coloured(*it)) t.add(cloud_.colours[*it]);
    }
    return t;
  }

  // Each side refitted (Sec. IV-A): one pass for one side, the other by difference.
  void split(std::uint32_t* begin, std::uint32_t* mid, std::uint32_t* end, const CellIndex& cell,
             const Eigen::Vector3d& corner, const Sums& t, std::uint32_t depth) {
    const Sums left = sums(begin, mid, corner);
    fit(begin, mid, cell, corner, left, depth + 1);
    fit(mid, end, cell, corner, t.minus(left), depth + 1);
  }

  // Partitions coloured points by the colour plane; an uncoloured point joins the side
  // whose (coloured) spatial mean is nearer, since it has no colour to decide by.
  bool colour_split(std::uint32_t* begin, std::uint32_t* end, const Moments& m, const Sums& t,
                    const CellIndex& cell, const Eigen::Vector3d& corner, std::uint32_t depth) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(m.colour_cov);
    const Eigen::Vector3d e = es.eigenvectors().col(2);
    std::uint32_t* uncoloured =
        std::partition(begin, end, [&](std::uint32_t i) { return coloured(i); });
    std::uint32_t* mid = std::partition(begin, uncoloured, [&](std::uint32_t i) {
      return e.dot(colour_of(cloud_.colours[i]) - m.colour_mean) < 0.0;
    });
    const std::size_t min = params_.min_points;
    if (static_cast<std::size_t>(mid - begin) < min ||
        static_cast<std::size_t>(uncoloured - mid) < min) {
      return false;
    }
    if (uncoloured != end) {
      const Eigen::Vector3d ma = mean_position(begin, mid);
      const Eigen::Vector3d mb = mean_position(mid, uncoloured);
      std::uint32_t* split_u = std::partition(uncoloured, end, [&](std::uint32_t i) {
        const Eigen::Vector3d p = cloud_.positions[i].cast<double>();
        return (p - ma).squaredNorm() <= (p - mb).squaredNorm();
      });
      // [a coloured | b coloured | a uncoloured | b uncoloured] -> a, then b.
      std::rotate(mid, uncoloured, split_u);
      mid += split_u - uncoloured;
    }
    ++stats_.colour_splits;
    split(begin, mid, end, cell, corner, t, depth);
    return true;
  }

  Eigen::Vector3d mean_position(const std::uint32_t* begin, const std::uint32_t* end) const {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (const std::uint32_t* it = begin; it != end; ++it)
      s += cloud_.positions[*it].cast<double>();
    return s / static_cast<double>(end - begin);
  }

  const PointCloud& cloud_;
  const NdtParams& params_;
  const bool use_colour_;
  std::vector<NdtGaussian>& out_;
  NdtBuildStats& stats_;
};

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("NdtParams: " + what);
}

}  // namespace

void validate(const NdtParams& p) {
  require(std::isfinite(p.cell_size) && p.cell_size > 0.0, "cell_size must be > 0 m");
  require(p.min_points >= 2, "min_points must be >= 2 (Eq. 3 divides by N - 1)");
  require(std::isfinite(p.split_threshold) && p.split_threshold >= 0.0,
          "split_threshold must be >= 0");
  require(std::isfinite(p.colour_split_threshold) && p.colour_split_threshold >= 0.0,
          "colour_split_threshold must be >= 0");
  require(p.max_split_depth <= 24, "max_split_depth must be <= 24");
  require(std::isfinite(p.spatial_noise_sigma) && p.spatial_noise_sigma > 0.0,
          "spatial_noise_sigma must be > 0 m");
  require(std::isfinite(p.colour_noise_sigma) && p.colour_noise_sigma > 0.0,
          "colour_noise_sigma must be > 0");
  require(std::isfinite(p.max_eigenvalue_ratio) && p.max_eigenvalue_ratio >= 1.0,
          "max_eigenvalue_ratio must be >= 1");
  const auto known = [](auto e, int n) {
    return static_cast<int>(e) >= 0 && static_cast<int>(e) < n;
  };
  require(known(p.split_criterion, 2) && known(p.colour_split_criterion, 2),
          "unknown SplitCriterion");
  require(known(p.query.distance, 2), "unknown ScoreDistance");
  require(known(p.query.neighbours, 3), "unknown NeighbourCandidates");
  require(std::isfinite(p.query.spatial_tolerance) && p.query.spatial_tolerance >= 0.0,
          "query.spatial_tolerance must be >= 0");
  require(std::isfinite(p.query.colour_tolerance) && p.query.colour_tolerance >= 0.0,
          "query.colour_tolerance must be >= 0");
}

namespace {

// Points per binning chunk. Fixed, so that the model does not depend on how many threads
// run the chunks: each chunk's sums are merged in chunk order. Below 2^16, so that a
// chunk's local cell ids fit 16 bits (with kNoCell).
constexpr std::size_t kChunk = std::size_t{1} << 15;
constexpr std::uint16_t kNoCell = std::numeric_limits<std::uint16_t>::max();
constexpr std::size_t kNotGathered = std::numeric_limits<std::size_t>::max();

// The cells one chunk of points falls into, with their sums.
struct Chunk {
  FlatCellMap<std::uint32_t> ids{256};  // cell key -> local cell
  std::vector<std::uint64_t> keys;      // per local cell
  std::vector<CellIndex> cells;
  std::vector<Eigen::Vector3d> corners;
  std::vector<Sums> sums;
  std::vector<std::uint32_t> global;  // per local cell: the cell's global id
  std::vector<std::size_t> cursor;    // per local cell: where its points go when gathered
  std::size_t non_finite = 0;
  std::size_t out_of_range = 0;
};

// Grid cells (Sec. IV) of points [first, last): the cell of each point (local[i]) and the
// sums of each cell.
void bin(const PointCloud& cloud, std::size_t first, std::size_t last, double cell_size,
         bool use_colour, Chunk& chunk, std::uint16_t* local) {
  const auto inv_cell = static_cast<float>(1.0 / cell_size);
  // A chunk of scan points covers a few hundred cells: reserved so that they rarely grow
  // (growth copies every Sums, and its fresh pages fault).
  constexpr std::size_t kExpectedCells = 1024;
  chunk.keys.reserve(kExpectedCells);
  chunk.cells.reserve(kExpectedCells);
  chunk.corners.reserve(kExpectedCells);
  chunk.sums.reserve(kExpectedCells);
  // Consecutive points mostly share a cell, or alternate between two (a floor at z = 0).
  std::uint64_t key0 = ndt_detail::kEmptyKey;
  std::uint64_t key1 = ndt_detail::kEmptyKey;
  std::uint32_t id0 = 0;
  std::uint32_t id1 = 0;
  for (std::size_t i = first; i < last; ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    local[i] = kNoCell;
    if (!p.allFinite()) {
      ++chunk.non_finite;
      continue;
    }
    const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv_cell);
    if (!c) {
      ++chunk.out_of_range;
      continue;
    }
    const std::uint64_t key = ndt_detail::pack(*c);
    std::uint32_t id = id0;
    if (key == key1) {
      std::swap(key0, key1);
      std::swap(id0, id1);
      id = id0;
    } else if (key != key0) {
      bool inserted = false;
      id = chunk.ids.find_or_insert(key, static_cast<std::uint32_t>(chunk.keys.size()), inserted);
      if (inserted) {
        chunk.keys.push_back(key);
        chunk.cells.push_back(*c);
        chunk.corners.push_back(Eigen::Vector3d(c->x, c->y, c->z) * cell_size);
        chunk.sums.emplace_back();
      }
      key1 = key0;
      id1 = id0;
      key0 = key;
      id0 = id;
    }
    const bool coloured = use_colour && cloud.colour_valid[i] != 0;
    Sums& t = chunk.sums[id];
    t.add(p, chunk.corners[id]);
    if (coloured) t.add(cloud.colours[i]);
    local[i] = static_cast<std::uint16_t>(id);
  }
}

// The points [first, last) of the chunk's cells that split, at their cells' cursors.
void gather(std::size_t first, std::size_t last, const std::uint16_t* local, Chunk& chunk,
            std::uint32_t* order) {
  for (std::size_t i = first; i < last; ++i) {
    if (local[i] == kNoCell) continue;
    std::size_t& cursor = chunk.cursor[local[i]];
    if (cursor != kNotGathered) order[cursor++] = static_cast<std::uint32_t>(i);
  }
}

void run_sequentially(std::size_t count, const std::function<void(std::size_t)>& task) {
  for (std::size_t i = 0; i < count; ++i) task(i);
}

}  // namespace

NdtBuildResult build_colour_ndt(const PointCloud& cloud, const NdtParams& params) {
  return build_colour_ndt(cloud, params, run_sequentially);
}

NdtBuildResult build_colour_ndt(const PointCloud& cloud, const NdtParams& params,
                                const NdtTaskRunner& run) {
  validate(params);
  assert(cloud.valid());
  if (cloud.size() >= std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument(
        "build_colour_ndt: clouds of 2^32 points or more are not supported");
  }
  NdtBuildStats stats;
  stats.input_points = cloud.size();
  const bool use_colour = params.colour && cloud.has_colour();

  // Pass 1, per chunk: the cell of every point, and per cell the sums of Eq. 2 and 3.
  const std::size_t chunk_count = (cloud.size() + kChunk - 1) / kChunk;
  std::vector<Chunk> chunks(chunk_count);
  // Uninitialised: bin() writes every entry (zeroing first would only add page faults).
  auto local = std::make_unique_for_overwrite<std::uint16_t[]>(cloud.size());
  run(chunk_count, [&](std::size_t k) {
    bin(cloud, k * kChunk, std::min(cloud.size(), (k + 1) * kChunk), params.cell_size, use_colour,
        chunks[k], local.get());
  });

  // Merged in chunk order: the cells and their sums over the whole cloud.
  FlatCellMap<std::uint32_t> ids(1024);
  std::vector<CellIndex> cells;
  std::vector<Eigen::Vector3d> corners;
  std::vector<Sums> sums;
  // Reserved for the most cells there can be (each chunk's all new): growing instead
  // would copy every Sums and touch fresh pages at each doubling; reserved pages that
  // are never used are never touched.
  std::size_t local_cells = 0;
  for (const Chunk& chunk : chunks) local_cells += chunk.keys.size();
  cells.reserve(local_cells);
  corners.reserve(local_cells);
  sums.reserve(local_cells);
  for (Chunk& chunk : chunks) {
    stats.skipped_non_finite += chunk.non_finite;
    stats.skipped_out_of_range += chunk.out_of_range;
    chunk.global.resize(chunk.keys.size());
    for (std::size_t l = 0; l < chunk.keys.size(); ++l) {
      bool inserted = false;
      const std::uint32_t id =
          ids.find_or_insert(chunk.keys[l], static_cast<std::uint32_t>(cells.size()), inserted);
      if (inserted) {
        cells.push_back(chunk.cells[l]);
        corners.push_back(chunk.corners[l]);
        sums.emplace_back();
      }
      sums[id].add(chunk.sums[l]);
      chunk.global[l] = id;
    }
  }
  stats.occupied_cells = cells.size();

  // Cells in key order, so that the model does not depend on the order of the points.
  std::vector<std::uint32_t> by_key(cells.size());
  std::iota(by_key.begin(), by_key.end(), 0U);
  std::sort(by_key.begin(), by_key.end(), [&](std::uint32_t a, std::uint32_t b) {
    return ndt_detail::pack(cells[a]) < ndt_detail::pack(cells[b]);
  });

  // Cells with at least min_points get Gaussians (Sec. IV). Their points are gathered,
  // each cell's together and in cloud order: for the recursion of those that split, and
  // for every Gaussian's extents (CellFitter::measure_extents).
  std::vector<std::size_t> gathered_at(cells.size(), kNotGathered);
  std::vector<std::uint32_t> model_cells;
  std::size_t gathered = 0;
  for (std::uint32_t id : by_key) {
    if (sums[id].position.n < params.min_points) {
      ++stats.sparse_cells;
      continue;
    }
    model_cells.push_back(id);
    gathered_at[id] = gathered;
    gathered += static_cast<std::size_t>(sums[id].position.n);
  }
  stats.model_cells = model_cells.size();
  // Indices, not copies of the points: fresh memory costs page faults, and these cells'
  // points lie together in scan order anyway.
  auto order = std::make_unique_for_overwrite<std::uint32_t[]>(gathered);
  if (gathered > 0) {
    std::vector<std::size_t> next(gathered_at);
    for (Chunk& chunk : chunks) {
      chunk.cursor.resize(chunk.keys.size());
      for (std::size_t l = 0; l < chunk.keys.size(); ++l) {
        const std::uint32_t id = chunk.global[l];
        chunk.cursor[l] = next[id];
        if (next[id] != kNotGathered)
          next[id] += static_cast<std::size_t>(chunk.sums[l].position.n);
      }
    }
    run(chunk_count, [&](std::size_t k) {
      gather(k * kChunk, std::min(cloud.size(), (k + 1) * kChunk), local.get(), chunks[k],
             order.get());
    });
  }
  chunks = {};
  local.reset();

  // Gaussians (Eq. 2, 3), split adaptively (Sec. IV-A, C), in tasks of consecutive cells
  // holding about kChunk points each; concatenated in key order.
  std::vector<std::size_t> task_start{0};
  {
    std::size_t points_in_task = 0;
    for (std::size_t k = 0; k < model_cells.size(); ++k) {
      points_in_task += static_cast<std::size_t>(sums[model_cells[k]].position.n);
      if (points_in_task >= kChunk && k + 1 < model_cells.size()) {
        task_start.push_back(k + 1);
        points_in_task = 0;
      }
    }
    task_start.push_back(model_cells.size());
  }
  const std::size_t task_count = task_start.size() - 1;
  std::vector<std::vector<NdtGaussian>> task_gaussians(task_count);
  std::vector<NdtBuildStats> task_stats(task_count);
  run(task_count, [&](std::size_t t) {
    CellFitter fitter(cloud, params, use_colour, task_gaussians[t], task_stats[t]);
    for (std::size_t k = task_start[t]; k < task_start[t + 1]; ++k) {
      const std::uint32_t id = model_cells[k];
      std::uint32_t* begin = order.get() + gathered_at[id];
      fitter.fit(begin, begin + sums[id].position.n, cells[id], corners[id], sums[id], 0);
    }
  });
  std::vector<NdtGaussian> gaussians;
  std::size_t total = 0;
  for (const std::vector<NdtGaussian>& g : task_gaussians) total += g.size();
  gaussians.reserve(total);
  for (std::size_t t = 0; t < task_count; ++t) {
    gaussians.insert(gaussians.end(), task_gaussians[t].begin(), task_gaussians[t].end());
    const NdtBuildStats& s = task_stats[t];
    stats.used_points += s.used_points;
    stats.gaussians_with_colour += s.gaussians_with_colour;
    stats.spatial_splits += s.spatial_splits;
    stats.colour_splits += s.colour_splits;
    stats.depth_limited += s.depth_limited;
  }
  stats.gaussians = gaussians.size();
  return {ColourNdt(params, std::move(gaussians)), stats};
}

}  // namespace patrol
