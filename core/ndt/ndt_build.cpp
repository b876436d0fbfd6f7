// Building the Colour 3D-NDT (paper Sec. IV): grid cells, Gaussians (Eq. 2, 3), adaptive
// spatial (Sec. IV-A, Eq. 4, 5) and colour (Sec. IV-C) splitting, regularisation.

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "core/ndt/colour_ndt.hpp"

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;

// Mean and unbiased covariance (Eq. 2, 3) of the positions, and of the colours of the
// coloured points, of one (sub-)cell.
struct Moments {
  std::size_t count = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  std::size_t colour_count = 0;
  Eigen::Vector3d colour_mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d colour_cov = Eigen::Matrix3d::Zero();
};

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

class Fitter {
 public:
  Fitter(const PointCloud& cloud, const NdtParams& params, bool use_colour,
         std::vector<NdtGaussian>& out, NdtBuildStats& stats)
      : cloud_(cloud), params_(params), use_colour_(use_colour), out_(out), stats_(stats) {}

  // Fits the points order[begin, end) of `cell`, splitting recursively.
  void fit(std::uint32_t* begin, std::uint32_t* end, const CellIndex& cell, std::uint32_t depth) {
    const Moments m = moments(begin, end);
    const bool may_split = depth < params_.max_split_depth;
    const std::size_t min = params_.min_points;

    // Sec. IV-A: split where the ellipsoid is voluminous (Eq. 4), at the plane through the
    // mean orthogonal to the largest eigenvector (Eq. 5), each side refitted.
    // The product of the eigenvalues is the determinant: no decomposition unless we split.
    if (params_.split && volume(m.cov, params_.split_criterion) > params_.split_threshold) {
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
          fit(begin, mid, cell, depth + 1);
          fit(mid, end, cell, depth + 1);
          return;
        }
      }
    }

    // Sec. IV-C: split in colour space when the largest colour eigenvalue is large, the
    // same way (plane through the colour mean orthogonal to its largest eigenvector).
    if (use_colour_ && params_.colour_split && m.colour_count >= min) {
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(m.colour_cov);
      if (largest(es.eigenvalues(), params_.colour_split_criterion) >
          params_.colour_split_threshold) {
        if (!may_split) {
          ++stats_.depth_limited;
        } else if (colour_split(begin, end, es.eigenvectors().col(2), m.colour_mean, cell, depth)) {
          return;
        }
      }
    }
    emit(m, cell);
  }

 private:
  bool coloured(std::uint32_t i) const { return use_colour_ && cloud_.colour_valid[i] != 0; }

  Moments moments(const std::uint32_t* begin, const std::uint32_t* end) const {
    Moments m;
    m.count = static_cast<std::size_t>(end - begin);
    for (const std::uint32_t* it = begin; it != end; ++it) {
      m.mean += cloud_.positions[*it].cast<double>();
      if (coloured(*it)) {
        m.colour_mean += colour_of(cloud_.colours[*it]);
        ++m.colour_count;
      }
    }
    m.mean /= static_cast<double>(m.count);
    if (m.colour_count > 0) m.colour_mean /= static_cast<double>(m.colour_count);
    // Second pass about the mean: a one-pass sum of squares loses the ~1e-5 m^2 normal
    // variance of a wall against coordinates of tens of metres.
    for (const std::uint32_t* it = begin; it != end; ++it) {
      const Eigen::Vector3d d = cloud_.positions[*it].cast<double>() - m.mean;
      m.cov.noalias() += d * d.transpose();
      if (coloured(*it)) {
        const Eigen::Vector3d dc = colour_of(cloud_.colours[*it]) - m.colour_mean;
        m.colour_cov.noalias() += dc * dc.transpose();
      }
    }
    if (m.count > 1) m.cov /= static_cast<double>(m.count - 1);
    if (m.colour_count > 1) m.colour_cov /= static_cast<double>(m.colour_count - 1);
    return m;
  }

  // Partitions coloured points by the colour plane; an uncoloured point joins the side
  // whose (coloured) spatial mean is nearer, since it has no colour to decide by.
  bool colour_split(std::uint32_t* begin, std::uint32_t* end, const Eigen::Vector3d& e,
                    const Eigen::Vector3d& colour_mean, const CellIndex& cell,
                    std::uint32_t depth) {
    std::uint32_t* uncoloured =
        std::partition(begin, end, [&](std::uint32_t i) { return coloured(i); });
    std::uint32_t* mid = std::partition(begin, uncoloured, [&](std::uint32_t i) {
      return e.dot(colour_of(cloud_.colours[i]) - colour_mean) < 0.0;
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
    fit(begin, mid, cell, depth + 1);
    fit(mid, end, cell, depth + 1);
    return true;
  }

  Eigen::Vector3d mean_position(const std::uint32_t* begin, const std::uint32_t* end) const {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (const std::uint32_t* it = begin; it != end; ++it)
      s += cloud_.positions[*it].cast<double>();
    return s / static_cast<double>(end - begin);
  }

  void emit(const Moments& m, const CellIndex& cell) {
    NdtGaussian g;
    g.cell = cell;
    g.point_count = static_cast<std::uint32_t>(m.count);
    g.mean = m.mean.cast<float>();
    g.covariance = regularise(m.cov, params_.spatial_noise_sigma * params_.spatial_noise_sigma,
                              params_.max_eigenvalue_ratio);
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
  require(std::isfinite(p.query.support_tolerance) && p.query.support_tolerance >= 0.0,
          "query.support_tolerance must be >= 0");
}

NdtBuildResult build_colour_ndt(const PointCloud& cloud, const NdtParams& params) {
  validate(params);
  assert(cloud.valid());
  if (cloud.size() >= std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument(
        "build_colour_ndt: clouds of 2^32 points or more are not supported");
  }
  NdtBuildStats stats;
  stats.input_points = cloud.size();
  const bool use_colour = params.colour && cloud.has_colour();
  const auto inv_cell = static_cast<float>(1.0 / params.cell_size);
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  // Grid cells (Sec. IV): the cell of each point, and the points per cell.
  std::vector<std::uint32_t> cell_of_point(cloud.size(), kNone);
  std::vector<CellIndex> cells;
  std::vector<std::uint32_t> counts;
  FlatCellMap<std::uint32_t> cell_ids(cloud.size() / 64 + 16);
  std::uint64_t last_key = ndt_detail::kEmptyKey;
  std::uint32_t last_id = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    if (!p.allFinite()) {
      ++stats.skipped_non_finite;
      continue;
    }
    const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv_cell);
    if (!c) {
      ++stats.skipped_out_of_range;
      continue;
    }
    const std::uint64_t key = ndt_detail::pack(*c);
    if (key != last_key) {  // consecutive points mostly share a cell
      bool inserted = false;
      last_id = cell_ids.find_or_insert(key, static_cast<std::uint32_t>(cells.size()), inserted);
      if (inserted) {
        cells.push_back(*c);
        counts.push_back(0);
      }
      last_key = key;
    }
    ++counts[last_id];
    cell_of_point[i] = last_id;
  }
  stats.occupied_cells = cells.size();

  // Cells in key order, so that the model does not depend on the order of the points.
  std::vector<std::uint32_t> by_key(cells.size());
  std::iota(by_key.begin(), by_key.end(), 0U);
  std::sort(by_key.begin(), by_key.end(), [&](std::uint32_t a, std::uint32_t b) {
    return ndt_detail::pack(cells[a]) < ndt_detail::pack(cells[b]);
  });
  std::vector<std::uint32_t> start(cells.size() + 1, 0);  // by cell id
  {
    std::uint32_t offset = 0;
    for (std::uint32_t id : by_key) {
      start[id] = offset;
      offset += counts[id];
    }
  }
  std::vector<std::uint32_t> order(cloud.size() - stats.skipped_non_finite -
                                   stats.skipped_out_of_range);
  {
    std::vector<std::uint32_t> cursor(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (cell_of_point[i] != kNone)
        order[cursor[cell_of_point[i]]++] = static_cast<std::uint32_t>(i);
    }
  }
  cell_of_point = {};

  // Gaussians per cell with at least min_points (Sec. IV, Eq. 2, 3), split adaptively.
  std::vector<NdtGaussian> gaussians;
  gaussians.reserve(cells.size());
  Fitter fitter(cloud, params, use_colour, gaussians, stats);
  for (std::uint32_t id : by_key) {
    if (counts[id] < params.min_points) {
      ++stats.sparse_cells;
      continue;
    }
    ++stats.model_cells;
    std::uint32_t* begin = order.data() + start[id];
    fitter.fit(begin, begin + counts[id], cells[id], 0);
  }
  stats.gaussians = gaussians.size();
  return {ColourNdt(params, std::move(gaussians)), stats};
}

}  // namespace patrol
