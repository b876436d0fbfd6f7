#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hardware/sim/geometry.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol::sim {

/// What an edit of a variant did to the reference world.
enum class ChangeKind { moved, removed, added, recoloured, retextured, swapped };

/// A place where a detector should report a difference.
enum class RegionRole {
  old_place,   ///< where the object was in the reference (now gone: "disappeared")
  new_place,   ///< where the object is in the variant ("appeared")
  appearance,  ///< same geometry, other colour or texture
};

struct GroundTruthRegion {
  RegionRole role = RegionRole::old_place;
  OrientedBox box;     ///< world (= model) frame
  std::string object;  ///< the object whose box this is
  /// True when a range sensor can see this region change; false when only colour can
  /// (recolour, a swap of equal shapes, an object thinner than the geometric limit).
  bool geometric = true;
};

/// One ground-truth change: one edit (or the edits sharing a change id and object).
struct GroundTruthChange {
  std::string id;  ///< the edit's "change" (e.g. "A", "b")
  ChangeKind kind = ChangeKind::moved;
  std::string object;                 ///< the edited object
  std::string other;                  ///< swap: the second object
  int object_id = -1;                 ///< stable id of `object`
  std::optional<OrientedBox> before;  ///< the object in the reference world (not for added)
  std::optional<OrientedBox> after;   ///< the object in the variant (not for removed)
  bool geometric = true;              ///< any region geometric
  std::string description;
  std::vector<GroundTruthRegion> regions;
};

struct GroundTruthParams {
  /// An object whose smallest extent is below this (metres) changes no range reading
  /// beyond the laser's noise (about 1 cm): the paper's paper stripe (b).
  double min_geometric_extent_m = 0.02;
  /// Two swapped objects whose box sizes agree within this (metres) leave the geometry
  /// unchanged: the paper's swapped boxes (a).
  double equal_size_tolerance_m = 0.005;
};

/// The changes that turn the reference world of `scene` into `variant`, with the regions
/// where a detector should find them. Nothing but the scene is needed.
std::vector<GroundTruthChange> ground_truth_changes(const Scene& scene, std::string_view variant,
                                                    const GroundTruthParams& params = {});

std::string_view to_string(ChangeKind kind);
std::string_view to_string(RegionRole role);

}  // namespace patrol::sim
