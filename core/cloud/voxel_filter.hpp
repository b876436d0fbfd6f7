#pragma once

#include "core/cloud/point_cloud.hpp"

namespace patrol {

/// `cloud` reduced to one point per occupied cubic voxel of edge `voxel_m` (metres): the
/// centroid of its points, coloured with the mean colour of its coloured points (and
/// uncoloured if it has none). Scalar fields are dropped. Voxels appear in the order their
/// first point does, so the result is a function of the input. `voxel_m` <= 0 returns
/// the positions and colours unchanged.
PointCloud voxel_downsample(const PointCloud& cloud, double voxel_m);

}  // namespace patrol
