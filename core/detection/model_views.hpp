#pragma once

// What detection needs of a reference model beyond its NDT: the visibility map of its
// tour and its camera images as reference views.

#include <span>
#include <vector>

#include "core/detection/change_detector.hpp"
#include "core/model/reference_model.hpp"
#include "core/visibility/free_space.hpp"
#include "core/visibility/surface_samples.hpp"
#include "core/visibility/visibility_map.hpp"

namespace patrol {

/// The visibility map of the model's tour: every reference scan's kept cloud (robot
/// frame, ModelSettings::scan_cloud_voxel_m) traced from its sensor origin, both carried
/// into the model frame by the scan's T_model_robot.
VisibilityMap build_visibility(const ReferenceModel& model, const VisibilityParams& params = {});

/// The reference returns of the model's tour (every reference scan's kept cloud, in the
/// model frame) as SurfaceSamples for the detector's pass confirmation.
SurfaceSamples build_surface_samples(const ReferenceModel& model, double cell_m = 0.02);

/// The range images of the model's tour for the detector's free-space score: every
/// reference scan's kept cloud around its sensor origin, both in the model frame.
FreeSpace build_free_space(const ReferenceModel& model, const FreeSpaceParams& params = {});

/// The images of one reference scan as views for evidence crops, posed in the model frame
/// by the scan's T_model_robot.
std::vector<ReferenceView> reference_views(const ModelScanInfo& info,
                                           std::span<const ScanImage> images);

}  // namespace patrol
