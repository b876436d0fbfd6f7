#pragma once

// What the reference tour saw of space (beyond the paper, DESIGN.md Sec. 3 "Visibility"):
// a sparse voxel map of how many reference rays passed through each voxel and how many
// ended in it, with the directions the ends were seen from. It answers whether a point
// lies in space the reference saw free, saw occupied or never saw (a current point
// there is "unknown", never a change), and which reference-occupied voxels a current
// scan's rays pass through from a direction the reference saw them from (something
// there has disappeared). docs/visibility.md gives the format and the measured cost.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/ndt/cell_map.hpp"

namespace patrol {

/// Parameters of the map; stored with it (its meaning depends on them).
struct VisibilityParams {
  /// Voxel edge, metres. 0.1 m resolves the paper's smallest change (box E, 0.15 x 0.25 x
  /// 0.4 m) by several voxels per face while a 10 x 10 x 3 m room stays a few hundred
  /// thousand observed voxels (docs/visibility.md).
  double voxel_size = 0.1;
  /// Rays are followed at most this far, metres; a longer return adds free space up to
  /// here and no hit. Indoor laser returns beyond it are rare and their angular spacing
  /// (0.25 deg is 13 cm at 30 m) no longer resolves a voxel.
  double max_range_m = 30.0;
  /// One ray per scan and endpoint cell of this edge, to the centroid of that cell's
  /// returns, metres (0: every return is a ray). A tilting laser puts thousands of
  /// returns per square metre on near surfaces; half a voxel keeps every voxel's ray
  /// while cutting the traversal work ~10x (docs/visibility.md measures both).
  double ray_dedupe_m = 0.05;

  /// A voxel with fewer observations (passes + hits) than this was never seen.
  std::uint32_t min_observations = 1;
  /// A seen voxel is occupied when it has at least this many hits ...
  std::uint32_t occupied_min_hits = 1;
  /// ... making at least this fraction of its observations. Rays grazing a surface pass
  /// through the voxels it lies in, so a surface voxel has passes too: a floor voxel
  /// seen at a grazing angle has ~1 hit in 5-10 observations.
  double occupied_min_fraction = 0.1;
};

/// What the reference saw of one voxel.
enum class SpaceState : std::uint8_t {
  kUnseen = 0,    ///< no reference ray passed through or ended in it
  kFree = 1,      ///< rays passed through it (and few ended there)
  kOccupied = 2,  ///< rays ended in it: a surface was there
};

/// Counts of one voxel.
struct VoxelCounts {
  std::uint16_t passes = 0;  ///< rays that went through it (saturating)
  std::uint16_t hits = 0;    ///< rays that ended in it (saturating)
  /// Bit k: some hit came along direction bin k (see direction_bin()).
  std::uint32_t hit_directions = 0;
};

/// The number of direction bins (a Fibonacci sphere, ~36 degrees apart).
inline constexpr int kDirectionBins = 32;
/// The bin nearest to the unit direction `d`.
int direction_bin(const Eigen::Vector3f& d);
/// The unit centre direction of bin `k`.
Eigen::Vector3f direction_bin_centre(int k);
/// The bins whose centres lie within `angle_rad` of the unit direction `d`.
std::uint32_t direction_bins_within(const Eigen::Vector3f& d, double angle_rad);
/// The mean of the centres of the bins set in `bins` (not normalised; zero for none).
Eigen::Vector3f direction_bins_mean(std::uint32_t bins);

/// Counts of one insert_scan().
struct VisibilityInsertStats {
  std::size_t returns = 0;          ///< points given
  std::size_t skipped_invalid = 0;  ///< non-finite, or at the origin
  std::size_t rays = 0;             ///< rays traced (after dedupe)
  std::size_t clipped = 0;          ///< rays longer than max_range_m (no hit counted)
  std::size_t voxel_visits = 0;     ///< voxels stepped through, hits included
};

/// One current ray through one candidate voxel, for the caller's confirmation.
struct RayPass {
  Eigen::Vector3f origin;  ///< sensor origin, model frame
  Eigen::Vector3f end;     ///< the return (after dedupe: the cell centroid)
  CellIndex voxel;         ///< the reference-occupied voxel passed through
  float t_enter = 0.0F;    ///< segment fractions (0 at origin, 1 at end) inside the voxel
  float t_exit = 0.0F;
};

/// Options of disappeared().
struct DisappearedParams {
  /// A voxel counts as passed only when the ray leaves it at least this far before its
  /// return, metres: a return on a surface is within noise of the voxel it lies in and
  /// of the voxel before. Default: one voxel plus 3 sigma of laser range noise.
  double end_clearance_m = 0.13;
  /// A pass counts only when some reference hit of the voxel came from a direction within
  /// this angle of the current ray, radians (at bin resolution): a surface seen face-on
  /// by the reference and now passed by a ray along it is most likely still there
  /// (voxels are coarser than surfaces).
  double similar_direction_rad = 0.7854;  // 45 degrees
};

/// A reference-occupied voxel that current rays pass through.
struct PassedVoxel {
  CellIndex voxel;
  std::uint32_t passes = 0;        ///< confirmed passes (similar direction, accepted)
  std::uint32_t current_hits = 0;  ///< current returns (before dedupe) that end in it
  VoxelCounts reference;           ///< what the reference saw there
};

struct DisappearedResult {
  std::vector<PassedVoxel> voxels;     ///< ordered by voxel key (x, then y, then z)
  std::size_t rays = 0;                ///< current rays traced (after dedupe)
  std::size_t candidate_passes = 0;    ///< passes through reference-occupied voxels
  std::size_t rejected_direction = 0;  ///< ... whose direction the reference never saw
  std::size_t rejected_by_caller = 0;  ///< ... that the caller's confirmation refused
};

/// Bytes that are not a visibility map this build can read.
class VisibilityFormatError : public std::runtime_error {
 public:
  enum class Kind { kBadMagic, kUnsupportedVersion, kTruncated, kChecksumMismatch, kInvalid };
  VisibilityFormatError(Kind kind, const std::string& what)
      : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// Sparse voxel map of reference ray counts. Built by insert_scan() per reference scan;
/// queries are const and may run concurrently (with no insert in between).
class VisibilityMap {
 public:
  /// The byte format version serialise() writes and deserialise() reads.
  static constexpr std::uint32_t kFormatVersion = 1;

  /// Throws std::invalid_argument naming the first parameter that makes no sense.
  explicit VisibilityMap(const VisibilityParams& params = {});

  const VisibilityParams& params() const { return params_; }
  std::size_t voxel_count() const { return voxels_.size(); }
  std::size_t scans() const { return scans_; }
  std::size_t rays() const { return rays_; }
  /// Heap bytes of the in-memory map.
  std::size_t memory_bytes() const { return voxels_.memory_bytes(); }

  /// Adds one scan: a ray from `origin` to every return, all in the model frame. Every
  /// voxel a ray passes through before its return's voxel gets a pass, that voxel a hit
  /// with the ray's direction bin.
  VisibilityInsertStats insert_scan(const Eigen::Vector3f& origin,
                                    std::span<const Eigen::Vector3f> returns);

  /// The voxel holding `p` (nullopt for non-finite or out-of-range coordinates).
  std::optional<CellIndex> voxel_of(const Eigen::Vector3f& p) const;
  /// The centre of a voxel, metres.
  Eigen::Vector3f centre_of(const CellIndex& voxel) const;
  /// The counts of a voxel (all zero when never observed).
  VoxelCounts counts(const CellIndex& voxel) const;
  SpaceState state(const CellIndex& voxel) const;
  /// The state of the voxel holding `p`; kUnseen for a point outside the grid.
  SpaceState state(const Eigen::Vector3f& p) const;
  /// True when every voxel on the segment a -> b, except those within `end_clearance_m`
  /// of b, is not occupied: b can be seen from a (occlusion by reference surfaces).
  bool line_of_sight(const Eigen::Vector3f& a, const Eigen::Vector3f& b,
                     double end_clearance_m) const;

  /// The caller's confirmation of one pass (true: count it). Called only for passes
  /// through reference-occupied voxels from a similar direction.
  using PassFilter = std::function<bool(const RayPass&)>;

  /// Reference-occupied voxels that the rays of a current scan (origin and returns in the
  /// model frame) pass through, each pass from a direction some reference hit of the
  /// voxel came from and accepted by `filter` (null: all accepted). Rays are deduplicated
  /// as insert_scan() does.
  DisappearedResult disappeared(const Eigen::Vector3f& origin,
                                std::span<const Eigen::Vector3f> returns,
                                const DisappearedParams& q = {},
                                const PassFilter& filter = nullptr) const;

  /// Every observed voxel with its counts, in key order (x, then y, then z).
  std::vector<std::pair<CellIndex, VoxelCounts>> voxels() const;

  /// The compact little-endian byte form (docs/visibility.md); deserialise(serialise())
  /// is equal.
  std::vector<std::uint8_t> serialise() const;
  /// Reads serialise()'s bytes; throws VisibilityFormatError naming the problem.
  static VisibilityMap deserialise(std::span<const std::uint8_t> bytes);

 private:
  struct Ray {
    Eigen::Vector3f end;
    std::uint32_t returns = 0;  ///< returns merged into it
  };
  // The rays of one scan after dedupe (ray_dedupe_m), in first-seen order.
  std::vector<Ray> dedupe(std::span<const Eigen::Vector3f> returns, std::size_t& skipped) const;

  VisibilityParams params_;
  double inv_voxel_size_ = 10.0;
  ndt_detail::FlatCellMap<VoxelCounts> voxels_;
  std::size_t scans_ = 0;
  std::size_t rays_ = 0;
};

/// Throws std::invalid_argument naming the first parameter that makes no sense.
void validate(const VisibilityParams& params);

}  // namespace patrol
