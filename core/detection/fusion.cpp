#include "core/detection/fusion.hpp"

#include <algorithm>
#include <numeric>
#include <optional>

#include "core/visibility/voxel_traversal.hpp"

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;
using ndt_detail::pack;

std::uint32_t find_root(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

std::vector<CellIndex> cells_of(const std::vector<Eigen::Vector3f>& points, float inv) {
  std::vector<CellIndex> cells;
  FlatCellMap<std::uint8_t> seen(points.size() / 4 + 16);
  bool inserted = false;
  for (const Eigen::Vector3f& p : points) {
    const std::optional<CellIndex> c = ndt_detail::cell_of(p, inv);
    if (!c) continue;
    seen.find_or_insert(pack(*c), 1, inserted);
    if (inserted) cells.push_back(*c);
  }
  return cells;
}

// True when the segment a -> b comes within `radius` of `centre`.
bool segment_near(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& centre,
                  float radius) {
  const Eigen::Vector3f d = b - a;
  const float dd = d.squaredNorm();
  const float t = dd > 0.0F ? std::clamp((centre - a).dot(d) / dd, 0.0F, 1.0F) : 0.0F;
  return (a + t * d - centre).squaredNorm() <= radius * radius;
}

struct Merged {
  ChangeRegion region;
  std::vector<CellIndex> cells;
  std::vector<std::size_t> reporters;  // scan indices
  Eigen::Vector3f centre;              // bounding sphere of the cells
  float radius = 0.0F;
};

}  // namespace

FusionResult fuse_detections(std::span<const ScanDetection> scans, const FusionParams& params) {
  FusionResult out;
  const auto inv = static_cast<float>(1.0 / params.cell_m);

  // Every region of every pose, with its cells.
  struct Source {
    std::size_t scan;
    const ChangeRegion* region;
    std::vector<CellIndex> cells;
  };
  std::vector<Source> sources;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    for (const ChangeRegion& r : scans[k].regions) {
      sources.push_back({k, &r, cells_of(r.points, inv)});
    }
  }
  out.stats.input_regions = sources.size();

  // Merge regions of one kind whose cells overlap or touch (union-find over sources).
  std::vector<std::uint32_t> parent(sources.size());
  std::iota(parent.begin(), parent.end(), 0U);
  std::array<FlatCellMap<std::uint32_t>, kRegionKindCount> owner;
  bool inserted = false;
  const int reach = params.merge_touching ? 1 : 0;
  for (std::size_t s = 0; s < sources.size(); ++s) {
    FlatCellMap<std::uint32_t>& map = owner[static_cast<std::size_t>(sources[s].region->kind)];
    for (const CellIndex& c : sources[s].cells) {
      for (int dx = -reach; dx <= reach; ++dx) {
        for (int dy = -reach; dy <= reach; ++dy) {
          for (int dz = -reach; dz <= reach; ++dz) {
            const std::uint32_t* o = map.find(pack({c.x + dx, c.y + dy, c.z + dz}));
            if (o == nullptr) continue;
            const std::uint32_t a = find_root(parent, static_cast<std::uint32_t>(s));
            const std::uint32_t b = find_root(parent, *o);
            if (a != b) parent[std::max(a, b)] = std::min(a, b);
          }
        }
      }
    }
    for (const CellIndex& c : sources[s].cells) {
      map.find_or_insert(pack(c), static_cast<std::uint32_t>(s), inserted);
    }
  }

  // One merged region per group, in the order of each group's first source.
  std::vector<Merged> merged;
  std::vector<std::int64_t> group_of(sources.size(), -1);
  for (std::size_t s = 0; s < sources.size(); ++s) {
    const std::uint32_t root = find_root(parent, static_cast<std::uint32_t>(s));
    if (group_of[root] < 0) {
      group_of[root] = static_cast<std::int64_t>(merged.size());
      merged.emplace_back();
    }
    Merged& m = merged[static_cast<std::size_t>(group_of[root])];
    const ChangeRegion& r = *sources[s].region;
    ChangeRegion& g = m.region;
    if (m.reporters.empty()) {
      g.kind = r.kind;
      g.centroid.setZero();
    }
    // The evidence of the largest member.
    if (r.point_count > 0 && (m.reporters.empty() || r.point_count > g.point_count)) {
      g.current_crop = r.current_crop;
      g.reference_crop = r.reference_crop;
    }
    const auto n_old = static_cast<float>(g.point_count);
    const auto n_new = static_cast<float>(r.point_count);
    if (n_old + n_new > 0.0F) {
      g.centroid = (g.centroid * n_old + r.centroid * n_new) / (n_old + n_new);
      g.mean_score = (g.mean_score * n_old + r.mean_score * n_new) / (n_old + n_new);
    }
    g.max_score = std::max(g.max_score, r.max_score);
    g.point_count += r.point_count;
    g.points.insert(g.points.end(), r.points.begin(), r.points.end());
    if (std::find(m.reporters.begin(), m.reporters.end(), sources[s].scan) == m.reporters.end()) {
      m.reporters.push_back(sources[s].scan);
    }
    m.cells.insert(m.cells.end(), sources[s].cells.begin(), sources[s].cells.end());
  }
  for (Merged& m : merged) {
    std::sort(m.cells.begin(), m.cells.end(),
              [](const CellIndex& a, const CellIndex& b) { return pack(a) < pack(b); });
    m.cells.erase(std::unique(m.cells.begin(), m.cells.end()), m.cells.end());
    std::sort(m.reporters.begin(), m.reporters.end());
    ChangeRegion& g = m.region;
    if (g.points.size() > params.max_region_points) {
      std::vector<Eigen::Vector3f> kept;
      kept.reserve(params.max_region_points);
      for (std::size_t i = 0; i < params.max_region_points; ++i) {
        kept.push_back(g.points[i * g.points.size() / params.max_region_points]);
      }
      g.points = std::move(kept);
    }
    g.box = oriented_box(g.points);
    for (std::size_t k : m.reporters) g.seen_by.push_back(scans[k].scan_id);
    Eigen::AlignedBox3f box;
    for (const CellIndex& c : m.cells) {
      const Eigen::Vector3f lo(static_cast<float>(c.x), static_cast<float>(c.y),
                               static_cast<float>(c.z));
      box.extend(lo / inv);
      box.extend((lo + Eigen::Vector3f::Ones()) / inv);
    }
    m.centre = box.center();
    m.radius = 0.5F * box.diagonal().norm();
  }

  // Every merged cell: which region, which of its cells.
  struct Entry {
    std::uint32_t region;
    std::uint32_t slot;
  };
  std::vector<std::pair<std::uint64_t, Entry>> entries;
  std::size_t slots = 0;
  std::vector<std::size_t> slot_base(merged.size());
  for (std::size_t m = 0; m < merged.size(); ++m) {
    slot_base[m] = slots;
    for (const CellIndex& c : merged[m].cells) {
      entries.push_back(
          {pack(c), {static_cast<std::uint32_t>(m), static_cast<std::uint32_t>(slots++)}});
    }
  }
  std::sort(entries.begin(), entries.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  struct Range {
    std::uint32_t first = 0;
    std::uint32_t count = 0;
  };
  FlatCellMap<Range> lookup(entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    Range& r =
        lookup.find_or_insert(entries[i].first, Range{static_cast<std::uint32_t>(i), 0}, inserted);
    ++r.count;
  }

  // What each pose that did not report a region saw of its cells.
  constexpr std::uint8_t kContradicts = 1;
  std::vector<std::uint8_t> flags(slots);
  std::vector<std::size_t> confirm(merged.size());
  std::vector<std::size_t> last_ray(merged.size());
  std::vector<std::uint32_t> near;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::fill(flags.begin(), flags.end(), 0);
    std::fill(confirm.begin(), confirm.end(), 0);
    std::fill(last_ray.begin(), last_ray.end(), SIZE_MAX);
    const ScanDetection& scan = scans[k];
    const Eigen::Vector3d o = scan.origin.cast<double>();
    for (std::size_t ray = 0; ray < scan.rays.size(); ++ray) {
      const LabelledRay& r = scan.rays[ray];
      if (r.label == PointLabel::kUnknown || r.label == PointLabel::kInvalid) continue;
      bool any = false;
      for (const Merged& m : merged)
        any = any || segment_near(scan.origin, r.end, m.centre, m.radius);
      if (!any) continue;
      const std::optional<CellIndex> end = ndt_detail::cell_of(r.end, inv);
      traverse_voxels(o, r.end.cast<double>(), 1.0 / params.cell_m,
                      [&](const CellIndex& c, double, double) {
                        const Range* range = lookup.find(pack(c));
                        if (range == nullptr) return true;
                        const bool ends = end && c == *end;
                        for (std::uint32_t i = 0; i < range->count; ++i) {
                          const Entry& e = entries[range->first + i].second;
                          const RegionKind kind = merged[e.region].region.kind;
                          bool confirms = false;
                          bool contradicts = false;
                          if (kind == RegionKind::kAppeared) {
                            confirms = ends && r.label == PointLabel::kAppeared;
                            contradicts = !ends;  // saw through it: nothing there
                          } else if (kind == RegionKind::kColour) {
                            confirms = ends && r.label == PointLabel::kColour;
                            contradicts = ends && r.label == PointLabel::kUnchanged;
                          } else {
                            confirms = !ends;  // saw through the vanished surface too
                            contradicts = ends && r.label == PointLabel::kUnchanged;
                          }
                          if (confirms && last_ray[e.region] != ray) {
                            last_ray[e.region] = ray;
                            ++confirm[e.region];
                          }
                          if (contradicts) flags[e.slot] |= kContradicts;
                        }
                        return true;
                      });
    }
    for (std::size_t m = 0; m < merged.size(); ++m) {
      Merged& g = merged[m];
      if (std::find(g.reporters.begin(), g.reporters.end(), k) != g.reporters.end()) continue;
      if (confirm[m] >= params.min_confirming_rays) {
        g.region.seen_by.push_back(scan.scan_id);
        ++out.stats.confirmations;
        continue;
      }
      std::size_t contradicted = 0;
      for (std::size_t s = 0; s < g.cells.size(); ++s) {
        contradicted += (flags[slot_base[m] + s] & kContradicts) != 0 ? 1U : 0U;
      }
      if (contradicted >= params.min_contradicting_cells &&
          static_cast<double>(contradicted) >=
              params.min_contradicted_cells * static_cast<double>(g.cells.size())) {
        g.region.contradicted_by.push_back(scan.scan_id);
        ++out.stats.contradictions;
      }
    }
  }

  for (Merged& m : merged) {
    ChangeRegion& g = m.region;
    g.transient =
        g.seen_by.size() == 1 && g.contradicted_by.size() >= params.min_contradicting_poses;
    out.stats.transient += g.transient ? 1U : 0U;
    out.regions.push_back(std::move(g));
  }
  std::stable_sort(out.regions.begin(), out.regions.end(),
                   [](const ChangeRegion& a, const ChangeRegion& b) { return a.kind < b.kind; });
  out.stats.regions = out.regions.size();
  return out;
}

}  // namespace patrol
