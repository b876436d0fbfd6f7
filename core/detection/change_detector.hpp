#pragma once

// Detection of one patrol scan (paper Sec. V, and DESIGN.md Sec. 3 beyond it): the
// registered scan in the model frame, colours normalised (Sec. IV-B), every point scored
// spatially (Eq. 6) and in colour (Eq. 7) against the Colour 3D-NDT, labelled with the
// visibility map's help, disappeared reference surfaces found along the current rays,
// and the high-difference points and cells grouped into change regions with image
// evidence.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"
#include "core/colour/illumination.hpp"
#include "core/detection/change_region.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/scan/scan.hpp"
#include "core/visibility/free_space.hpp"
#include "core/visibility/surface_samples.hpp"
#include "core/visibility/visibility_map.hpp"

namespace patrol {

/// Thresholds and sizes of detection. Defaults were chosen on the simulated evaluation
/// (docs/detection.md gives the measurements); the paper gives none (it shows scores
/// only, Fig. 8).
struct DetectionParams {
  /// Colour normalisation of the current scan: must be the one the model was built with.
  IlluminationParams illumination;
  /// The NDT query; nullopt: the model's own defaults.
  std::optional<NdtQueryParams> query;

  /// A point whose spatial score (Sec. V-A, 1 - exp(-d^2)) reaches this is spatially
  /// different: d >= 2.1 standard deviations outside the Gaussian's support.
  float spatial_threshold = 0.99F;
  /// A spatially explained point whose colour score (Sec. V-B) reaches this has another
  /// colour: d >= 2.1 colour standard deviations (>= ~6 RGB units past the cell's spread).
  float colour_threshold = 0.99F;
  /// A spatially different point within this distance (plus the NDT query's own noise
  /// allowance, spatial_tolerance x spatial_noise_sigma) of the support of a reference
  /// Gaussian is taken as unchanged, metres: registration error (up to ~0.5 deg, i.e.
  /// 4 cm at 5 m) moves whole surfaces by more than the 1 cm the NDT resolves. 0: off
  /// (the paper).
  double registration_tolerance_m = 0.04;

  /// Free space seen by the reference rays (when the detector has a FreeSpace): a point
  /// whose place the reference saw free by `excess` beyond FreeSpaceParams::margin_m
  /// scores 1 - exp(-(excess / free_space_sigma_m)^2), and its spatial score is the larger
  /// of that and the NDT's (Eq. 6). Metres: the laser's range noise (1 cm,
  /// NdtParams::spatial_noise_sigma), so the score reads as Eq. 6's, in noise deviations
  /// past the margin.
  double free_space_sigma_m = 0.01;
  /// The reference scans asked: those whose sensors stood nearest the patrol scan's (0:
  /// all). They saw its surfaces from about where it stands, and the cost per point
  /// grows with the scans asked.
  std::size_t free_space_scans = 6;
  /// A point whose free-space score reaches spatial_threshold is appeared, whatever the
  /// registration tolerance and the visibility map say: the margin already holds the
  /// registration error, and the reference saw the place. Off: such a point is labelled
  /// by the rules below on its (larger) spatial score.
  bool free_space_appears = false;

  /// Use the visibility map (when the detector has one): "unknown" for points in space
  /// the reference never saw, and disappeared surfaces. Off: the paper, where an
  /// unexplained point is a change wherever it is.
  bool use_visibility = true;
  /// A spatially unexplained point in an occupied voxel lying behind the nearest planar
  /// reference Gaussian, as the reference saw it (on the side away from the directions
  /// its hits came from), by more than this is unknown, metres: a voxel holding a thin
  /// wall is occupied by its front face and says nothing about its back.
  double behind_surface_m = 0.03;
  /// A spatially unexplained point in a seen voxel with a never-seen face neighbour is
  /// unknown too: free space is known at voxel resolution only, and rays that passed a
  /// corner a few centimetres behind it make a voxel free that also holds a surface the
  /// reference never saw (the back of a partition next to its end).
  bool unseen_neighbour_is_unknown = true;
  /// Which voxel passes are candidates (see VisibilityMap::disappeared).
  DisappearedParams disappeared;
  /// A candidate pass is confirmed against the reference NDT Gaussians of the voxel's
  /// cell. A planar one (smallest standard deviation below `planar_ratio` times the middle
  /// one) is a surface patch: the ray must cross its plane inside the patch (sqrt(3)
  /// sigma along each in-plane axis, a uniform patch's half-width, shrunk by
  /// pass_edge_margin_m so that a slightly misregistered ray past an object's edge does
  /// not count) and its return must lie beyond the plane by pass_min_penetration_sigma
  /// normal deviations plus registration_tolerance_m: a ray ending on the surface, or
  /// grazing it, does not pass through it.
  double planar_ratio = 0.25;
  /// The in-plane shrink of a patch for the crossing test, metres.
  double pass_edge_margin_m = 0.02;
  /// With the reference returns (SurfaceSamples) a crossing is confirmed only where the
  /// reference had returns at the crossing and this far from it on both sides along
  /// both in-plane axes of the patch (for a volumetric Gaussian: both axes across the
  /// ray), each within one sample cell of the patch's plane (of the crossing, along the
  /// ray), metres. A Gaussian's support reaches past the real edge of a board or a
  /// corner, and a ray passing just beyond the edge crosses it there: 3 cm is 3 sigma of
  /// the laser's range noise (NdtParams::spatial_noise_sigma) plus the sample cell's
  /// rounding, so a ray grazing a real edge is not taken for one through the surface.
  /// Negative: the Gaussian test alone (as before the samples).
  double pass_interior_margin_m = 0.03;
  /// Only a Gaussian of at least this many reference returns confirms a pass: the plane
  /// and extent of a few returns are not a surface's. Colour splits leave such Gaussians
  /// at the edges of surfaces, where the camera mixes two colours (5-21 returns on
  /// reading_room's shelf edge, tilted 15 deg off the surface they belong to), and a ray
  /// grazing the real surface crosses their tilted plane. 25: the returns a change needs
  /// (min_region_points); 0: every Gaussian.
  std::uint32_t pass_min_gaussian_points = 25;
  /// A volumetric Gaussian (a corner the splitting left whole, clutter) is passed when
  /// the ray comes within this many standard deviations of its mean (Mahalanobis) ...
  double pass_max_mahalanobis = 1.5;
  /// ... and its return lies this many deviations beyond (both kinds).
  double pass_min_penetration_sigma = 4.0;
  /// A voxel is disappeared when confirmed passes make at least this share of the
  /// current rays that pass or end in it: a surface partly still there stops most rays.
  double disappeared_min_fraction = 0.6;
  /// ... and at least this many confirmed passes.
  std::uint32_t disappeared_min_passes = 1;

  /// Per-scan white balance before the colour score (beyond the paper): the chromaticity
  /// normalisation (Sec. IV-B) cancels a gain of the light, not a colour cast, and a
  /// tinted light moves every surface's chromaticity by about the same factor per
  /// channel. The factors are estimated robustly (the median per channel of the ratio
  /// between a current point's normalised colour and the colour mean of the reference
  /// Gaussian that explains it spatially; unchanged surfaces are most of any scan, so a
  /// changed poster or object does not move the median) and divided out (a diagonal von
  /// Kries correction). Off: the paper.
  bool white_balance = true;
  /// Points sampled (evenly over the scan) for the estimate.
  std::size_t white_balance_samples = 4000;
  /// Fewer explained samples than this: no correction (factors 1).
  std::size_t white_balance_min_samples = 200;
  /// A channel below this (RGB 0..255, normalised) in either colour says nothing about
  /// the ratio: its noise is a large fraction of it.
  double white_balance_min_channel = 20.0;
  /// Factors are clamped to [1 / this, this]: a larger cast is not a light but an error.
  double white_balance_max_factor = 2.0;

  /// Vanished colours (beyond the paper): the per-point query (Sec. V-B) pairs a point
  /// with the candidate Gaussian that explains its position and colour best, so a new
  /// poster in the colour of the wall just behind it is explained point by point. Per
  /// reference Gaussian, over the whole scan, two counts are compared instead: the points
  /// it is expected to explain (each point inside its support, as the query's 27 cells,
  /// shared among the candidates in proportion to their density there: coloured points
  /// over the support's volume, a uniform patch as in ScoreDistance::kOutsideSupport), and
  /// those it explains (the same shares weighted by each candidate's colour likelihood).
  /// A Gaussian expected to explain at least `vanished_min_expected` points that explains
  /// at most `vanished_max_share` of them has lost its colour: the points inside its
  /// support whose colour went to another Gaussian are labelled colour. A global shift of
  /// the light moves every colour alike and the nearest one still wins, so only a colour
  /// that is gone from its place counts. Off by default: it finds store_lab's replaced
  /// poster but also flags unchanged posters (docs/evaluation.md, "Vanished colours");
  /// with a share of 0.02 and 100 expected points (chosen on paper_lab, office_wing and
  /// store_lab) it adds no false alarm there, nor on reading_room (held out), but misses
  /// reading_room's cream-on-cream poster, whose colours normalise to the wall's.
  bool vanished_colours = false;
  /// Expected points below this: the Gaussian is not tested (as min_region_points).
  double vanished_min_expected = 25.0;
  /// Explained share at or below this: the colour is gone, in [0, 1).
  double vanished_max_share = 0.1;

  /// Clustering: high-difference points (and disappeared cells) are grouped by connected
  /// cells of this edge (26-neighbourhood), metres: two points up to ~1.7 cells apart join.
  double cluster_cell_m = 0.1;
  /// The minimum size of a change, one rule for every kind. A region of fewer members is
  /// dropped: current points (appeared, colour), or crossings of current rays through the
  /// vanished surface (disappeared). At the paper's sampling (SICK LMS 200 at 0.25 deg, a
  /// line every 0.53 deg at the 10 deg/s tilt of AcquisitionParams) one point stands for
  /// r^2 x 4.0e-5 m^2 of surface facing the sensor at range r, so 25 points are 0.009 m^2
  /// (a 10 x 10 cm patch) seen from 3 m and 0.025 m^2 (16 x 16 cm) from 5 m; the smallest
  /// change of the paper (Sec. VI-D, box E, 0.15 x 0.25 x 0.4 m) shows 25 from its
  /// smallest face up to 6.1 m. The rays of disappeared regions are the visibility map's,
  /// one per VisibilityParams::ray_dedupe_m (5 cm) cell of where they now end, so 25
  /// crossings are at least 25 such cells seen through the vanished surface: 25 x 25 cm of
  /// it just in front of what is now seen, less the farther that lies behind. Chosen on
  /// paper_lab (docs/evaluation.md): 25 and 50 keep all 13 ground-truth regions, 100
  /// loses the stripe b, 400 E's old place (its largest per pose is 285 crossings); the
  /// disappeared false alarms of the other scenes have 4-9 crossings.
  std::size_t min_region_points = 25;
  /// Regions whose largest extent is below this are dropped, metres.
  double min_region_extent_m = 0.05;
  /// Regions whose second largest extent is below this are dropped, metres: a line of
  /// points (a scan line across an edge, a corner seen past) is an artefact; every real
  /// change has some extent in two directions.
  double min_region_width_m = 0.03;
  /// Member points kept per region for fusion and drawing.
  std::size_t max_region_points = 4000;

  /// Evidence crops: margin around the projected box, as a fraction of its size ...
  double crop_margin = 0.25;
  /// ... and the smallest crop side, pixels.
  int min_crop_px = 64;
};

/// A reference camera image with its pose in the model frame, for evidence crops.
struct ReferenceView {
  std::string scan_id;
  int image_index = 0;
  cv::Mat bgr;
  PinholeCamera camera;
  Transform T_model_camera = Transform::Identity();
};

/// One deduplicated current ray end with its label, for fusion (which poses saw what).
struct LabelledRay {
  Eigen::Vector3f end;
  PointLabel label = PointLabel::kUnchanged;
};

/// Counts of one detection.
struct DetectionStats {
  std::size_t points = 0;
  std::array<std::size_t, kPointLabelCount> labels{};  ///< per PointLabel
  std::size_t no_model = 0;          ///< points with no Gaussian near (NDT kNoModel)
  std::size_t within_tolerance = 0;  ///< spatially flagged but within the tolerance
  std::size_t candidate_passes = 0;  ///< visibility: passes through occupied voxels
  std::size_t rejected_direction = 0;
  std::size_t rejected_by_ndt = 0;      ///< passes the NDT confirmation refused
  std::size_t passed_voxels = 0;        ///< voxels with a confirmed pass
  std::size_t disappeared_voxels = 0;   ///< ... meeting disappeared_min_fraction
  std::size_t regions_dropped = 0;      ///< clusters below the minimum sizes
  std::size_t rejected_by_samples = 0;  ///< passes the NDT took that the reference returns refused
  std::size_t colours_tested = 0;       ///< Gaussians expected to explain enough points
  std::size_t colours_vanished = 0;     ///< ... that explain almost none of them
  std::size_t vanished_colour_points = 0;  ///< points labelled colour for a vanished one
  std::size_t free_space_queries = 0;      ///< points asked of the free space (no return near)
  std::size_t free_space_points = 0;       ///< ... whose free-space score reaches spatial_threshold
  /// The white balance divided out of the normalised colours (1, 1, 1: none) and the
  /// samples it was estimated from.
  Eigen::Vector3f white_balance = Eigen::Vector3f::Ones();
  std::size_t white_balance_samples = 0;
};

/// The detection of one scan.
struct ScanDetection {
  std::string scan_id;
  Transform T_model_robot = Transform::Identity();
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();  ///< sensor origin, model frame
  /// The scan's points in the model frame with their original colours, and fields
  /// "scalar_spatial", "scalar_colour" (NaN where not scored) and "scalar_label"
  /// (PointLabel) for the difference cloud.
  PointCloud cloud;
  std::vector<PointLabel> labels;  ///< one per point of `cloud`
  /// One per point of `cloud`; `spatial` is the larger of the NDT's score and the
  /// free-space score.
  NdtScores scores;
  /// The free-space score per point of `cloud` (0: no evidence, or not asked).
  std::vector<float> free_space;
  /// Where current rays crossed vanished reference surfaces (model frame), with
  /// "scalar_spatial" (the cell's pass share) and "scalar_label" = kDisappeared.
  PointCloud disappeared_points;
  /// The disappeared voxels (visibility map cells).
  std::vector<CellIndex> disappeared_voxels;
  std::vector<ChangeRegion> regions;
  std::vector<LabelledRay> rays;  ///< deduplicated ends with labels, for fusion
  DetectionStats stats;
};

/// The field names of the difference cloud.
inline constexpr const char* kSpatialScoreField = "scalar_spatial";
inline constexpr const char* kColourScoreField = "scalar_colour";
inline constexpr const char* kLabelField = "scalar_label";

/// Detects changes in patrol scans against one reference model. Holds references to the
/// model and the visibility map, which must outlive it. detect() is const and may run
/// concurrently.
class ChangeDetector {
 public:
  /// `visibility` null: no visibility reasoning (the paper). `surfaces` (may be null:
  /// the Gaussian test alone) confirms passes through reference surfaces against the
  /// reference returns; `free_space` (may be null: the NDT's score alone) scores points
  /// in space the reference rays saw free; both must outlive the detector. Throws
  /// std::invalid_argument naming a parameter that makes no sense.
  ChangeDetector(const ColourNdt& model, const VisibilityMap* visibility,
                 std::vector<ReferenceView> views, const DetectionParams& params = {},
                 const SurfaceSamples* surfaces = nullptr, const FreeSpace* free_space = nullptr);

  const DetectionParams& params() const { return params_; }
  std::span<const ReferenceView> views() const { return views_; }

  /// Detects changes in `scan` (robot frame) registered at T_model_robot.
  ScanDetection detect(const Scan& scan, const Transform& T_model_robot) const;

  /// Fills the evidence crops of `region` from the images of `scan` (at T_model_robot)
  /// and the reference views.
  void add_evidence(ChangeRegion& region, const Scan& scan, const Transform& T_model_robot) const;

 private:
  // A Gaussian in its principal frame: rows of `axes` are the eigenvectors (ascending
  // eigenvalues), sigma their standard deviations, half_width the support (ColourNdt's
  // kOutsideSupport).
  struct Frame {
    Eigen::Vector3f mean;
    Eigen::Matrix3f axes;
    Eigen::Vector3f sigma;
    Eigen::Vector3f inv_sigma;
    Eigen::Vector3f half_width;
    // Vanished colours: log of the support's density (coloured points over the volume of the
    // support grown by the query's noise allowance), the colour covariance's inverse and
    // the log of its normalisation.
    float log_density = 0.0F;
    Eigen::Matrix3f colour_inv = Eigen::Matrix3f::Identity();
    float colour_log_norm = 0.0F;
  };

  bool within_tolerance(const Eigen::Vector3f& p) const;
  // True when `p` lies behind the nearest planar Gaussian as the reference saw it, with
  // `seen_along` the mean direction of the reference hits around it.
  bool behind_reference_surface(const Eigen::Vector3f& p, const Eigen::Vector3f& seen_along) const;
  // The NDT confirmation of a visibility pass; on success `crossing` is where the ray
  // comes closest to the reference surface.
  bool confirm_pass(const RayPass& pass, Eigen::Vector3f& crossing, bool& by_samples) const;
  // True when the reference returned points at `x` and `margin` from it along +-a and
  // +-b, each within one sample cell along `n`.
  bool sampled_around(const Eigen::Vector3f& x, const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                      const Eigen::Vector3f& n) const;
  /// The white balance of `normalised` (model frame, normalised colours): per-channel
  /// factors current / reference, and the samples used.
  Eigen::Vector3f estimate_white_balance(const PointCloud& normalised, std::size_t& used) const;
  // The free-space scores of d.cloud, folded into d.scores.spatial.
  void score_free_space(ScanDetection& d) const;
  void label_points(ScanDetection& d) const;
  void find_disappeared(ScanDetection& d) const;
  // Calls f(index, gaussian, frame) for every coloured Gaussian of the 27 cells around `p`
  // whose support (grown by the query's noise allowance) holds it.
  template <typename F>
  void for_colour_candidates(const Eigen::Vector3f& p, F&& f) const;
  // Vanished colours (DetectionParams::vanished_colours) from the normalised, balanced
  // colours the query scored.
  void label_vanished_colours(ScanDetection& d, const PointCloud& normalised) const;
  void build_regions(ScanDetection& d, const Scan& scan) const;

  const ColourNdt& model_;
  const VisibilityMap* visibility_;
  const SurfaceSamples* surfaces_;
  const FreeSpace* free_space_;
  std::vector<ReferenceView> views_;
  DetectionParams params_;
  NdtQueryParams query_;
  std::vector<Frame> frames_;  // per model Gaussian
};

/// Throws std::invalid_argument naming the first parameter that makes no sense.
void validate(const DetectionParams& params);

}  // namespace patrol
