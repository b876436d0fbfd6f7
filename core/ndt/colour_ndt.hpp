#pragma once

// The Colour 3D-NDT reference model (paper Sec. IV) and its per-point difference scores
// (Sec. V). Build with build_colour_ndt(), query with ColourNdt::query(), store with
// ColourNdt::serialise(); docs/ndt.md describes the choices and the byte format.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/cloud/point_cloud.hpp"
#include "core/ndt/cell_map.hpp"
#include "core/ndt/ndt_params.hpp"

namespace patrol {

/// One Gaussian of the model: a cell, or a sub-cell left by adaptive splitting.
struct NdtGaussian {
  CellIndex cell;                 ///< the grid cell it lies in
  std::uint32_t point_count = 0;  ///< points it was fitted to (Eq. 2, 3)
  Eigen::Vector3f mean;           ///< metres, model frame (Eq. 2)
  Eigen::Matrix3f covariance;     ///< m^2, unbiased (Eq. 3), regularised
  /// Where the reference had points (ScoreDistance::kOutsideSupport), metres, relative
  /// to `mean`: along the principal axes of `covariance` as principal_axes() gives them
  /// (ascending eigenvalues), the smallest and largest projection of the Gaussian's own
  /// points (extent_low <= 0 <= extent_high) ...
  Eigen::Vector3f extent_low = Eigen::Vector3f::Zero();
  Eigen::Vector3f extent_high = Eigen::Vector3f::Zero();
  /// ... and along the model's x, y, z axes, the box around them (box_low <= 0 <= box_high).
  Eigen::Vector3f box_low = Eigen::Vector3f::Zero();
  Eigen::Vector3f box_high = Eigen::Vector3f::Zero();
  /// Along the smallest principal axis, the half-width of the part of the points' spread
  /// that is not Gaussian noise, metres: sqrt(3) s with 1.2 s^4 = 3 m2^2 - m4 less two
  /// standard errors, or 0 (m2, m4: central moments of the projections; a Gaussian has
  /// m4 = 3 m2^2, a uniform extent of variance s^2 plus Gaussian noise
  /// m4 = 3 m2^2 - 1.2 s^4). 0 across a single noisy plane, ~t across two planes t apart.
  float across_half_width = 0.0F;
  std::uint32_t colour_point_count = 0;  ///< coloured points among them; 0: no colour
  Eigen::Vector3f colour_mean;           ///< RGB 0..255, normalised colours (Sec. IV-B)
  Eigen::Matrix3f colour_covariance;     ///< RGB^2, unbiased, regularised
  bool has_colour() const { return colour_point_count > 0; }
};

/// The principal axes of a (spatial or colour) covariance: the eigenvalues in ascending
/// order and the unit eigenvectors as the columns of `axes`, in that order.
struct PrincipalAxes {
  Eigen::Vector3d lambda;
  Eigen::Matrix3d axes;
};
/// The one decomposition the build measures a Gaussian's extents along and the query
/// scores along. Where eigenvalues are (nearly) equal the eigenvectors are arbitrary, so
/// both must take them from here, from the same stored covariance: then they are the same
/// bits.
PrincipalAxes principal_axes(const Eigen::Matrix3f& covariance);

/// Where the reference had points around one Gaussian: the spatial support that
/// ScoreDistance::kOutsideSupport scores against (docs/ndt.md, "Scores"), in float as the
/// query holds it. The one definition of a Gaussian's extent, for the query and for every
/// other user (the change detector's tolerance, visibility and colour tests).
struct SpatialSupport {
  Eigen::Vector3f mean;
  /// Rows: the principal axes of the covariance as principal_axes() gives them
  /// (ascending eigenvalues).
  Eigen::Matrix3f axes;
  Eigen::Vector3f lambda;      ///< the eigenvalues, m^2
  Eigen::Vector3f inv_lambda;  ///< their inverses (rounded from double, as the query uses them)
  /// Along the axes, from the mean (low <= 0 <= high), metres: the measured extents of
  /// the Gaussian's points, within the second-moment width of the variance beyond what
  /// the build raised and, across (axis 0), within the non-Gaussian spread.
  Eigen::Vector3f low;
  Eigen::Vector3f high;
  /// Along x, y, z, from the mean: the box around the Gaussian's points.
  Eigen::Vector3f box_low;
  Eigen::Vector3f box_high;

  /// p in the principal frame, relative to the mean.
  Eigen::Vector3f local(const Eigen::Vector3f& p) const { return axes * (p - mean); }
  /// The part of p's offset beyond the support grown by `margin` (metres; negative
  /// shrinks it), per principal axis ...
  Eigen::Vector3f beyond_axes(const Eigen::Vector3f& p, float margin) const;
  /// ... and per model axis, beyond the box.
  Eigen::Vector3f beyond_box(const Eigen::Vector3f& p, float margin) const;
  /// True when p lies inside the support grown by `margin`.
  bool holds(const Eigen::Vector3f& p, float margin) const;
  /// The query's d_s^2: the larger of the Mahalanobis distance of beyond_axes and
  /// |beyond_box|^2 / lambda_max (a lower bound of the distance to the points; docs/ndt.md).
  float distance2(const Eigen::Vector3f& p, float margin) const;
  /// A lower bound of the squared Euclidean distance from p to the support grown by
  /// `margin`, m^2: the larger of |beyond_axes|^2 and |beyond_box|^2.
  float gap2(const Eigen::Vector3f& p, float margin) const;
};
/// The support of g's spatial part in a model of `params`.
SpatialSupport spatial_support(const NdtGaussian& g, const NdtParams& params);
/// How far beyond a Gaussian's spatial support the query still explains a point, metres:
/// spatial_tolerance x spatial_noise_sigma with kOutsideSupport, 0 with kMahalanobis.
double spatial_support_margin(const NdtParams& params, const NdtQueryParams& query);

/// Where the query explains a colour (ScoreDistance::kOutsideSupport, docs/ndt.md): the
/// ellipsoid through the corners of the box of half-widths (second-moment width +
/// margin) along the colour covariance's principal axes.
struct ColourSupport {
  Eigen::Vector3f mean;
  Eigen::Matrix3f axes;        ///< rows: principal axes (ascending eigenvalues)
  Eigen::Vector3f inv_lambda;  ///< 1 / the eigenvalues (rounded from double, as the query)
  Eigen::Vector3f half_width;  ///< sqrt(6 (lambda - raised)) per axis, RGB units
  /// True when colour c lies inside the support grown by `margin` (RGB units).
  bool holds(const Eigen::Vector3f& c, float margin) const;
};
/// The colour support of g (which must have colour statistics) in a model of `params`.
ColourSupport colour_support(const NdtGaussian& g, const NdtParams& params);
/// The query's colour noise allowance, RGB units: colour_tolerance x colour_noise_sigma
/// with kOutsideSupport, 0 with kMahalanobis.
double colour_support_margin(const NdtParams& params, const NdtQueryParams& query);

/// What a score means for one point.
enum class ScoreStatus : std::uint8_t {
  kScored = 0,         ///< the score is valid
  kNoModel = 1,        ///< no Gaussian in the candidate cells: nothing to compare with
  kNotColoured = 2,    ///< colour only: the query point has no colour
  kNoColourModel = 3,  ///< colour only: the candidates carry no colour statistics
  kInvalidPoint = 4,   ///< non-finite coordinates
};

/// Scores of a cloud as arrays, one entry per point. A score is in [0, 1], 0 meaning
/// well explained by the model, and NaN wherever its status is not kScored.
struct NdtScores {
  std::vector<float> spatial;  ///< Sec. V-A
  std::vector<float> colour;   ///< Sec. V-B
  std::vector<ScoreStatus> spatial_status;
  std::vector<ScoreStatus> colour_status;

  std::size_t size() const { return spatial.size(); }
  void resize(std::size_t n);
};

/// Scores of one point; NaN wherever the status is not kScored.
struct NdtPointScore {
  float spatial = std::numeric_limits<float>::quiet_NaN();
  float colour = std::numeric_limits<float>::quiet_NaN();
  ScoreStatus spatial_status = ScoreStatus::kNoModel;
  ScoreStatus colour_status = ScoreStatus::kNoModel;
};

/// Bytes that are not a model this build can read.
class NdtFormatError : public std::runtime_error {
 public:
  enum class Kind { kBadMagic, kUnsupportedVersion, kTruncated, kChecksumMismatch, kInvalid };
  NdtFormatError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// The reference model. Immutable once built; queries are const and thread-safe.
class ColourNdt {
 public:
  /// The byte format version serialise() writes and deserialise() reads.
  static constexpr std::uint32_t kFormatVersion = 4;

  ColourNdt() : ColourNdt(NdtParams{}, {}) {}

  const NdtParams& params() const { return params_; }
  /// All Gaussians, ordered by cell (x, then y, then z), a cell's Gaussians together.
  std::span<const NdtGaussian> gaussians() const { return gaussians_; }
  bool empty() const { return gaussians_.empty(); }
  /// Cells holding at least one Gaussian.
  std::size_t cell_count() const { return cell_count_; }
  /// True when at least one Gaussian has colour statistics.
  bool has_colour() const { return has_colour_; }

  /// The grid cell holding `p`; nullopt for non-finite or absurdly far coordinates.
  std::optional<CellIndex> cell_of(const Eigen::Vector3f& p) const;
  /// The Gaussians of one cell (empty when it has none).
  std::span<const NdtGaussian> gaussians_in(const CellIndex& cell) const;
  /// The union of the cells holding Gaussians (cell-aligned); nullopt for an empty model.
  std::optional<Eigen::AlignedBox3f> bounds() const;

  /// Scores one point; `colour` null for an uncoloured point.
  NdtPointScore score(const Eigen::Vector3f& p, const Rgb* colour, const NdtQueryParams& q) const;
  NdtPointScore score(const Eigen::Vector3f& p, const Rgb* colour) const {
    return score(p, colour, params_.query);
  }

  /// Scores points [first, last) of `cloud` into the same entries of `out`, which must
  /// already have cloud.size() entries. Disjoint ranges may run on different threads;
  /// no allocation. Colours must be normalised as the model's were.
  void query(const PointCloud& cloud, std::size_t first, std::size_t last, const NdtQueryParams& q,
             NdtScores& out) const;
  /// Scores the whole cloud on the calling thread.
  NdtScores query(const PointCloud& cloud, const NdtQueryParams& q) const;
  NdtScores query(const PointCloud& cloud) const { return query(cloud, params_.query); }

  /// The compact little-endian byte form (docs/ndt.md); deserialise(serialise()) is equal.
  std::vector<std::uint8_t> serialise() const;
  /// Reads serialise()'s bytes; throws NdtFormatError naming the problem.
  static ColourNdt deserialise(std::span<const std::uint8_t> bytes);

  /// A model of these Gaussians (ordered as gaussians() says, covariances positive
  /// definite). build_colour_ndt() and deserialise() use it.
  ColourNdt(const NdtParams& params, std::vector<NdtGaussian> gaussians);

 private:
  // The Gaussians gaussians_[first, first + count) of one cell.
  struct CellRange {
    std::uint32_t first = 0;
    std::uint32_t count = 0;
    std::uint32_t bound = 0;  // the cell's entry in cell_bounds_
  };
  // The candidate Gaussians of a query point: the own cell's range first (if any), then
  // the neighbours', which are only looked up when the own cell leaves a point of the
  // batch unexplained (`complete` then).
  struct Candidates {
    std::array<CellRange, 27> ranges;
    int count = 0;
    bool complete = false;
    CellIndex cell;
    int corner = 0;
    NeighbourCandidates mode = NeighbourCandidates::kOwnCell;
  };
  // One SIMD width of query points, the lanes to score marked (colour_ndt.cpp).
  struct Batch;

  // corner: bit k set when the point is in the upper half of its cell along axis k.
  // Gathers the own cell, and the neighbours too when the own cell has no Gaussian.
  void gather(const CellIndex& cell, int corner, NeighbourCandidates mode, Candidates& out) const;
  // Adds the neighbours' ranges that out.mode asks for.
  void complete(Candidates& out) const;
  // Scores the points of `batch` against `c` (at least one candidate), completing `c`
  // when the own cell does not explain them all.
  void score_batch(Batch& batch, Candidates& c, const NdtQueryParams& q) const;
  template <bool kSupport>
  void score_batch(Batch& batch, Candidates& c, float spatial_margin, float colour_margin) const;

  NdtParams params_;
  std::vector<NdtGaussian> gaussians_;
  // The query's form of each Gaussian's spatial and colour parts (colour_ndt.cpp,
  // Value); colour only meaningful where coloured_.
  std::vector<float> spatial_lanes_;
  std::vector<float> colour_lanes_;
  std::vector<std::uint8_t> coloured_;
  // Per cell, a box around its Gaussians' supports for pruning whole neighbour cells.
  std::vector<float> cell_bounds_;
  ndt_detail::FlatCellMap<CellRange> cells_;
  std::size_t cell_count_ = 0;
  bool has_colour_ = false;
  float inv_cell_size_ = 2.0F;
};

/// Counts of a build: where the points went.
struct NdtBuildStats {
  std::size_t input_points = 0;
  std::size_t used_points = 0;           ///< points in cells that got Gaussians
  std::size_t skipped_non_finite = 0;    ///< NaN or inf coordinates
  std::size_t skipped_out_of_range = 0;  ///< beyond the +-2^20-cell grid
  std::size_t occupied_cells = 0;        ///< cells holding any point
  std::size_t sparse_cells = 0;          ///< occupied cells with fewer than min_points
  std::size_t model_cells = 0;           ///< cells holding Gaussians
  std::size_t gaussians = 0;
  std::size_t gaussians_with_colour = 0;
  std::size_t spatial_splits = 0;  ///< Sec. IV-A splits performed
  std::size_t colour_splits = 0;   ///< Sec. IV-C splits performed
  std::size_t depth_limited = 0;   ///< leaves that wanted a split at max depth
};

struct NdtBuildResult {
  ColourNdt model;
  NdtBuildStats stats;
};

/// Runs task(i) for every i in [0, count) and returns when all have run, in any order
/// and possibly concurrently: the caller's thread pool, since core starts no threads.
using NdtTaskRunner =
    std::function<void(std::size_t count, const std::function<void(std::size_t)>& task)>;

/// Builds the Colour 3D-NDT of `cloud` (positions in the model frame; colours already
/// normalised by the caller, see normalise_illumination). Points with colour_valid 0
/// count spatially but not in colour statistics. Throws std::invalid_argument for
/// parameters that make no sense.
NdtBuildResult build_colour_ndt(const PointCloud& cloud, const NdtParams& params = {});
/// The same, its work split into tasks that `run` may run concurrently. The model is bit
/// for bit the one of the sequential build, however the tasks are scheduled.
NdtBuildResult build_colour_ndt(const PointCloud& cloud, const NdtParams& params,
                                const NdtTaskRunner& run);

/// Throws std::invalid_argument naming the first parameter that makes no sense.
void validate(const NdtParams& params);

}  // namespace patrol
