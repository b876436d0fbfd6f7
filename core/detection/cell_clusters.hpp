#pragma once

// Connected components of grid cells, the clustering behind change regions.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "core/ndt/cell_map.hpp"

namespace patrol {

/// The connected components of `cells` (distinct) under the 26-neighbourhood: one
/// component id per cell, numbered 0.. in the order of each component's first cell.
std::vector<std::uint32_t> connected_cells(std::span<const CellIndex> cells,
                                           std::size_t& components);

}  // namespace patrol
