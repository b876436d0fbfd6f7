#include "hardware/sim/ground_truth.hpp"

#include <algorithm>

namespace patrol::sim {

namespace {

const ObjectSpec* find(const std::vector<ObjectSpec>& objects, const std::string& name) {
  const auto it = std::find_if(objects.begin(), objects.end(),
                               [&](const ObjectSpec& o) { return o.name == name; });
  return it == objects.end() ? nullptr : &*it;
}

ChangeKind kind_of(Edit::Op op) {
  switch (op) {
    case Edit::Op::move:
      return ChangeKind::moved;
    case Edit::Op::remove:
      return ChangeKind::removed;
    case Edit::Op::add:
      return ChangeKind::added;
    case Edit::Op::recolour:
      return ChangeKind::recoloured;
    case Edit::Op::retexture:
      return ChangeKind::retextured;
    case Edit::Op::swap:
      return ChangeKind::swapped;
  }
  return ChangeKind::moved;
}

}  // namespace

std::vector<GroundTruthChange> ground_truth_changes(const Scene& scene, std::string_view variant,
                                                    const GroundTruthParams& params) {
  const Variant& v = scene.variant(variant);
  const std::vector<ObjectSpec> after_objects = scene.objects_of(v.name);
  const auto box_before = [&](const std::string& name) -> std::optional<OrientedBox> {
    if (const ObjectSpec* o = find(scene.objects, name)) return o->world_bounds();
    return std::nullopt;
  };
  const auto box_after = [&](const std::string& name) -> std::optional<OrientedBox> {
    if (const ObjectSpec* o = find(after_objects, name)) return o->world_bounds();
    return std::nullopt;
  };
  const auto thick_enough = [&](const OrientedBox& b) {
    return 2.0 * b.half_extents.minCoeff() >= params.min_geometric_extent_m;
  };

  std::vector<GroundTruthChange> out;
  for (const Edit& e : v.edits) {
    // Edits sharing a change id on the same object (a move then a turn) are one change:
    // reference box before, final box after.
    const bool merged = std::any_of(out.begin(), out.end(), [&](const GroundTruthChange& c) {
      return c.id == e.change && c.object == e.object && c.kind == kind_of(e.op);
    });
    if (merged) continue;
    GroundTruthChange c;
    c.id = e.change;
    c.kind = kind_of(e.op);
    c.object = e.object;
    c.other = e.other;
    c.object_id = scene.object_id(e.object);
    c.description = e.description;
    c.before = box_before(e.object);
    c.after = box_after(e.object);
    switch (e.op) {
      case Edit::Op::move:
      case Edit::Op::remove:
      case Edit::Op::add: {
        const OrientedBox& any = c.before ? *c.before : *c.after;
        const bool geometric = e.geometric.value_or(thick_enough(any));
        if (c.before && e.op != Edit::Op::add) {
          c.regions.push_back({RegionRole::old_place, *c.before, c.object, geometric});
        }
        if (c.after && e.op != Edit::Op::remove) {
          c.regions.push_back({RegionRole::new_place, *c.after, c.object, geometric});
        }
        if (e.op == Edit::Op::add) c.before.reset();  // a re-added name is a new object
        break;
      }
      case Edit::Op::recolour:
      case Edit::Op::retexture:
        c.regions.push_back({RegionRole::appearance, c.after ? *c.after : *c.before, c.object,
                             e.geometric.value_or(false)});
        break;
      case Edit::Op::swap: {
        const auto a = box_before(e.object);
        const auto b = box_before(e.other);
        // Each object now stands where the other stood: if their shapes match, only
        // colour tells (the paper's change a); otherwise both places change shape.
        bool same_shape = false;
        if (a && b) {
          Eigen::Vector3d sa = a->half_extents;
          Eigen::Vector3d sb = b->half_extents;
          std::sort(sa.data(), sa.data() + 3);
          std::sort(sb.data(), sb.data() + 3);
          same_shape = (sa - sb).cwiseAbs().maxCoeff() * 2.0 <= params.equal_size_tolerance_m;
        }
        const bool geometric = e.geometric.value_or(!same_shape);
        const RegionRole role = geometric ? RegionRole::new_place : RegionRole::appearance;
        if (a) c.regions.push_back({role, *a, e.other, geometric});
        if (b) c.regions.push_back({role, *b, e.object, geometric});
        break;
      }
    }
    c.geometric = std::any_of(c.regions.begin(), c.regions.end(),
                              [](const GroundTruthRegion& r) { return r.geometric; });
    out.push_back(std::move(c));
  }
  return out;
}

std::string_view to_string(ChangeKind kind) {
  switch (kind) {
    case ChangeKind::moved:
      return "moved";
    case ChangeKind::removed:
      return "removed";
    case ChangeKind::added:
      return "added";
    case ChangeKind::recoloured:
      return "recoloured";
    case ChangeKind::retextured:
      return "retextured";
    case ChangeKind::swapped:
      return "swapped";
  }
  return "?";
}

std::string_view to_string(RegionRole role) {
  switch (role) {
    case RegionRole::old_place:
      return "old_place";
    case RegionRole::new_place:
      return "new_place";
    case RegionRole::appearance:
      return "appearance";
  }
  return "?";
}

}  // namespace patrol::sim
