#pragma once

#include <cstdint>

namespace patrol {

/// How a split threshold is read, since the paper's units are ambiguous (Sec. IV-A gives
/// 0.001 m^3 for a product of eigenvalues, which are variances in m^2; Sec. IV-C gives 10
/// for an eigenvalue "referring to RGB values", which reads like a deviation).
/// docs/ndt.md compares the two on the scales that matter.
enum class SplitCriterion : std::uint8_t {
  /// The eigenvalues themselves (variances: m^2 spatially, RGB^2 in colour).
  kVariance = 0,
  /// Their square roots (standard deviations: m spatially, RGB units in colour).
  kStandardDeviation = 1,
};

/// The distance d that enters the difference score 1 - exp(-d^2) (Sec. V, Eq. 6, 7).
enum class ScoreDistance : std::uint8_t {
  /// The Mahalanobis distance to the mean, Eq. 6 and 7 as printed. A surface point at
  /// the edge of its cell is sqrt(3) standard deviations from the mean in the plane, so
  /// correct points score ~0.95 there and 0.75 on average over a planar cell.
  kMahalanobis = 0,
  /// The Mahalanobis distance of the part of the offset that lies outside the support of
  /// the Gaussian, where the reference had points (NdtGaussian::extent_low .. box_high,
  /// measured at build; docs/ndt.md, Scores): along each principal axis the interval of
  /// its points' projections, within sqrt(6 (lambda - floor^2)) and, across (the smallest
  /// axis), within the non-Gaussian part of the spread, and along x, y, z the box around
  /// its points; plus NdtQueryParams::spatial_tolerance floor sigmas (the query point's
  /// own noise). Across a surface this is Eq. 6 beyond the noise band; along it, a point
  /// anywhere on the sampled patch is explained. In colour the support is the ellipsoid
  /// through the corners of the box of half-widths sqrt(6 (lambda - floor^2)) +
  /// NdtQueryParams::colour_tolerance floor sigmas.
  kOutsideSupport = 1,
};

/// Which cells' Gaussians are candidates for a query point (Sec. V keeps the best one).
enum class NeighbourCandidates : std::uint8_t {
  /// The point's own cell only: the paper's query.
  kOwnCell = 0,
  /// The own cell and the 7 neighbours that share its corner nearest to the point: the
  /// cells whose border is within half a cell. A Gaussian of a farther neighbour is at
  /// least half a cell away from the point, beyond its support (which reaches 0.21 cells
  /// past its own cell for a filled planar cell), so it can only matter where the near
  /// ones score worse than ~0.66 (docs/ndt.md measures the difference).
  kNearCorner = 1,
  /// The own cell and all 26 neighbours.
  kAll = 2,
};

/// Options of the difference query (Sec. V); stored with the model as its defaults.
struct NdtQueryParams {
  /// Also try the Gaussians of neighbouring cells, so that a point just across a cell
  /// border from the surface it belongs to is not flagged. Not in the paper.
  NeighbourCandidates neighbours = NeighbourCandidates::kAll;
  /// See ScoreDistance: kOutsideSupport, since Eq. 6 as printed flags most points of an
  /// unchanged plane (tests/unit/core/ndt/colour_ndt_test.cpp measures both).
  ScoreDistance distance = ScoreDistance::kOutsideSupport;
  /// kOutsideSupport only: how far beyond a Gaussian's support a point is still
  /// explained, in noise-floor standard deviations (spatial_noise_sigma and
  /// colour_noise_sigma). The query point has sensor noise of its own: without this
  /// margin a point one noise sigma off its surface has d^2 = 1 per noisy axis, and in
  /// colour, where all 3 axes are noisy, an unchanged wall scores ~0.9 on average
  /// (docs/ndt.md). A deviation of m floor sigmas beyond the margin scores 1 - exp(-m^2).
  /// Not in the paper.
  ///
  /// Spatially 1.5 sigmas (87% of noise-only deviations across a surface score 0): the
  /// ranking then tells a surface 2-3 cm in front of the reference's (a door slid in
  /// front of its wall) from the noise of the reference's own surface, while the
  /// detector's registration tolerance keeps both out of the labels. Chosen on the six
  /// evaluation runs (docs/evaluation.md, "The spatial and the colour allowance apart"):
  /// against 2 sigmas it raises every scene's spatial AUROC and adds no false alarm;
  /// 1 sigma adds one on the held-out reading_room, in both lightings.
  double spatial_tolerance = 1.5;
  /// In colour 2 sigmas (~95% per axis): narrower, the same runs gain colour false alarms
  /// (docs/evaluation.md, "The query's noise allowance").
  double colour_tolerance = 2.0;
};

/// Parameters of the Colour 3D-NDT (paper Sec. IV); defaults are the paper's where it
/// gives one.
struct NdtParams {
  /// Edge of a cubic grid cell, metres. The paper does not state its cell size (it only
  /// sub-samples its scans at 0.1 m); 0.5 m keeps a room-sized model to a few thousand
  /// cells and is large enough for the split criterion to act (docs/ndt.md).
  double cell_size = 0.5;
  /// A cell or sub-cell gets a Gaussian only with at least this many points (Sec. IV: 5);
  /// also the smallest side a split may leave, and the fewest coloured points for colour
  /// statistics.
  std::uint32_t min_points = 5;

  /// Adaptive spatial splitting (Sec. IV-A).
  bool split = true;
  /// Whether Eq. 4 multiplies variances or standard deviations.
  SplitCriterion split_criterion = SplitCriterion::kStandardDeviation;
  /// Split when the product of the three eigenvalues (or deviations) exceeds this: the
  /// paper's 0.001 (m^6 as variances, m^3 as deviations).
  double split_threshold = 0.001;

  /// Keep colour statistics per sub-cell (Sec. IV-B); needs a coloured cloud.
  bool colour = true;
  /// Split in colour space (Sec. IV-C).
  bool colour_split = true;
  /// Whether the largest colour eigenvalue is compared as a variance or a deviation.
  SplitCriterion colour_split_criterion = SplitCriterion::kStandardDeviation;
  /// Colour split when the largest colour eigenvalue (or deviation) exceeds this: the
  /// paper's 10, RGB 0..255 (RGB^2 as a variance, RGB units as a deviation).
  double colour_split_threshold = 10.0;

  /// Spatial and colour splits together stop at this depth (2^depth sub-cells at most),
  /// which bounds the work on volumetric clutter. Not in the paper.
  std::uint32_t max_split_depth = 8;

  /// Absolute floor on the spatial standard deviation along every axis, metres: the
  /// sensor's range noise (~1 cm for a SICK LMS 200). A planar or 5-point covariance is
  /// singular; the floor makes it invertible and stops the query from calling a point
  /// 1 mm off a noiseless plane a change.
  double spatial_noise_sigma = 0.01;
  /// Absolute floor on the colour standard deviation, RGB units (0..255): camera noise
  /// and 8-bit rounding, amplified by illumination normalisation in dark pixels. Uniform
  /// paint gives a near-singular colour covariance otherwise.
  double colour_noise_sigma = 3.0;
  /// Largest/smallest eigenvalue ratio after the floor (both spatial and colour): keeps
  /// the inverse well conditioned in float on large cells where the floor is tiny
  /// against the extent. 1000 (deviation ratio ~32): PCL's 100 suits registration but
  /// would thicken a 2 m planar cell to 6 cm.
  double max_eigenvalue_ratio = 1000.0;

  /// Defaults of the query, kept with the model.
  NdtQueryParams query;
};

}  // namespace patrol
