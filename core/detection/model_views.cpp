#include "core/detection/model_views.hpp"

#include "core/cloud/transform.hpp"

namespace patrol {

VisibilityMap build_visibility(const ReferenceModel& model, const VisibilityParams& params) {
  VisibilityMap map(params);
  for (std::size_t k = 0; k < model.size(); ++k) {
    const ModelScanInfo& info = model.info(k);
    const PointCloud in_model = transformed(model.scans()[k].points, info.T_model_robot);
    map.insert_scan(info.sensor_origin_model().cast<float>(), in_model.positions);
  }
  return map;
}

SurfaceSamples build_surface_samples(const ReferenceModel& model, double cell_m) {
  SurfaceSamples samples(cell_m);
  for (std::size_t k = 0; k < model.size(); ++k) {
    samples.insert(transformed(model.scans()[k].points, model.info(k).T_model_robot).positions);
  }
  return samples;
}

FreeSpace build_free_space(const ReferenceModel& model, const FreeSpaceParams& params) {
  FreeSpace free_space(params);
  for (std::size_t k = 0; k < model.size(); ++k) {
    const ModelScanInfo& info = model.info(k);
    free_space.insert_scan(info.sensor_origin_model().cast<float>(),
                           transformed(model.scans()[k].points, info.T_model_robot).positions);
  }
  return free_space;
}

std::vector<ReferenceView> reference_views(const ModelScanInfo& info,
                                           std::span<const ScanImage> images) {
  std::vector<ReferenceView> views;
  views.reserve(images.size());
  for (std::size_t i = 0; i < images.size(); ++i) {
    views.push_back({info.id, static_cast<int>(i), images[i].bgr, images[i].camera,
                     info.T_model_robot * images[i].T_robot_camera});
  }
  return views;
}

}  // namespace patrol
