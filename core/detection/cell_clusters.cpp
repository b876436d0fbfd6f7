#include "core/detection/cell_clusters.hpp"

#include <algorithm>
#include <cstdint>
#include <numeric>

namespace patrol {
namespace {

std::uint32_t find_root(std::vector<std::uint32_t>& parent, std::uint32_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];  // path halving
    i = parent[i];
  }
  return i;
}

}  // namespace

std::vector<std::uint32_t> connected_cells(std::span<const CellIndex> cells,
                                           std::size_t& components) {
  using ndt_detail::in_key_range;
  using ndt_detail::pack;
  ndt_detail::FlatCellMap<std::uint32_t> index(cells.size());
  bool inserted = false;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    index.find_or_insert(pack(cells[i]), static_cast<std::uint32_t>(i), inserted);
  }
  std::vector<std::uint32_t> parent(cells.size());
  std::iota(parent.begin(), parent.end(), 0U);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const CellIndex& c = cells[i];
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          const CellIndex n{c.x + dx, c.y + dy, c.z + dz};
          if (!in_key_range(n)) continue;
          const std::uint32_t* j = index.find(pack(n));
          if (j == nullptr) continue;
          const std::uint32_t a = find_root(parent, static_cast<std::uint32_t>(i));
          const std::uint32_t b = find_root(parent, *j);
          if (a != b) parent[std::max(a, b)] = std::min(a, b);
        }
      }
    }
  }
  // Renumber roots in first-appearance order.
  std::vector<std::uint32_t> id(cells.size(), UINT32_MAX);
  std::vector<std::uint32_t> out(cells.size());
  components = 0;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const std::uint32_t r = find_root(parent, static_cast<std::uint32_t>(i));
    if (id[r] == UINT32_MAX) id[r] = static_cast<std::uint32_t>(components++);
    out[i] = id[r];
  }
  return out;
}

}  // namespace patrol
