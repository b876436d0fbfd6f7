#pragma once

// Scoring a patrol's detections against ground truth (issue 5, DESIGN.md Sec. 4): which
// ground-truth changes the reported regions found, which regions are false alarms, and
// how well the per-point scores rank changed points above unchanged ones. The paper
// reports its experiment only qualitatively (Fig. 8); these are the numbers it lacks.
// Pure functions: `patrolctl eval` feeds them the simulator's truth, the daemon can feed
// them any truth it is given.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/detection/change_region.hpp"

namespace patrol {

/// The part a ground-truth region plays in its change.
enum class TruthRole : std::uint8_t {
  kOldPlace = 0,    ///< where an object was (now gone)
  kNewPlace = 1,    ///< where an object is now
  kAppearance = 2,  ///< same geometry, other colour or texture
};
std::string_view to_string(TruthRole role);

/// One place where a detector should report a difference, in the model frame.
struct TruthRegion {
  TruthRole role = TruthRole::kOldPlace;
  OrientedBox box;
  /// A range sensor can see it; false: colour only (a swap of equal boxes, a paper stripe).
  bool geometric = true;
};

/// One ground-truth change (an edit of the scene), with its regions.
struct TruthChange {
  std::string id;
  std::string description;
  std::vector<TruthRegion> regions;
};

struct TruthMatchParams {
  /// Ground-truth boxes are grown by this on every side before member points are tested,
  /// metres: the clustering's cell (DetectionParams::cluster_cell_m) plus a registration
  /// error of a few cm, since a region's points are the ray ends around the object, not
  /// the object's exact box.
  double margin_m = 0.1;
  /// A reported region overlaps a ground-truth region when at least this share of its
  /// member points lie in the grown box (a region reaching into a change with a few
  /// points is not a detection of it, and not excused as a false alarm either).
  double min_share = 0.25;
};

/// Whether a region of `kind` is a fitting report of a region of `role`: appeared at a
/// new place, disappeared at an old place, colour at an appearance change. A colour
/// region also fits an old or new place: a moved object changes the colours where it
/// went and uncovers others where it stood, and an operator is pointed at the right spot.
bool kind_fits(RegionKind kind, TruthRole role);

/// What one reported region is, against the truth.
struct ReportedMatch {
  /// The change and region it overlaps most (largest share), -1 when none: a false alarm
  /// unless transient.
  int change = -1;
  int region = -1;
  double share = 0.0;        ///< of its member points in that grown box
  bool fitting = false;      ///< kind_fits(kind, role of that region)
  bool transient = false;    ///< fusion flagged it: not an alarm, not scored
  bool false_alarm = false;  ///< an alarm overlapping no ground-truth region
};

/// Per ground-truth region: the reported regions that overlap it.
struct TruthRegionMatch {
  std::vector<std::size_t> fitting;  ///< reported regions of a fitting kind
  std::vector<std::size_t> other;    ///< overlapping, of another kind
  bool detected() const { return !fitting.empty(); }
};

struct TruthChangeMatch {
  std::vector<TruthRegionMatch> regions;  ///< per TruthChange::regions
  /// Detected: at least one of its regions detected.
  bool detected = false;
  /// Some appeared or disappeared region overlaps it: a colour-only change (all regions
  /// not geometric) should have none.
  bool range_region = false;
};

struct MatchSummary {
  std::size_t changes_total = 0;
  std::size_t changes_detected = 0;
  std::size_t regions_total = 0;  ///< ground-truth regions
  std::size_t regions_detected = 0;
  std::size_t reported = 0;   ///< reported regions
  std::size_t alarms = 0;     ///< of those, not transient
  std::size_t transient = 0;  ///< of those, transient
  std::size_t false_alarms = 0;
};

struct MatchResult {
  std::vector<ReportedMatch> reported;  ///< per reported region
  std::vector<TruthChangeMatch> truth;  ///< per ground-truth change
  MatchSummary summary;
};

/// Matches the reported (fused) regions to the ground truth. A ground-truth region is
/// detected when an alarm (a region not transient) of a fitting kind overlaps it
/// (TruthMatchParams::min_share of its member points in the box grown by margin_m); a change
/// is detected when any of its regions is. An alarm overlapping no ground-truth region is
/// a false alarm; one overlapping only regions of an unfitting kind is not (something did
/// change there) but does not detect them either. Transient regions are not alarms and
/// take no part. Regions without member points are boxed by their centroid.
MatchResult match_regions(std::span<const ChangeRegion> regions, std::span<const TruthChange> truth,
                          const TruthMatchParams& params = {});

/// How well scores rank positives above negatives.
struct RankingScores {
  std::size_t positives = 0;
  std::size_t negatives = 0;
  /// Area under the ROC curve: the probability that a random positive scores above a
  /// random negative, ties counting one half (Mann-Whitney U). nullopt without both
  /// classes.
  std::optional<double> auroc;
  /// Average precision: sum over the distinct score thresholds, from the highest, of
  /// precision x the gain in recall (tied scores are one threshold). nullopt without
  /// positives.
  std::optional<double> average_precision;
};

/// Scores `scores[i]` against `positive[i]` (non-zero: a changed point); non-finite scores
/// are skipped. Sizes must agree.
RankingScores rank_scores(std::span<const float> scores, std::span<const std::uint8_t> positive);

/// Median and worst of registration errors.
struct ErrorSummary {
  std::size_t count = 0;
  std::optional<double> median;
  std::optional<double> max;
};
/// The median (the mean of the two middle values for an even count) and the maximum.
ErrorSummary summarise_errors(std::vector<double> values);

}  // namespace patrol
