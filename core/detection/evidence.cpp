// Image evidence of a change region: the crop of the current image that sees it best and
// the crop of the reference image taken from the most similar viewpoint.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "core/detection/change_detector.hpp"

namespace patrol {
namespace {

struct Projection {
  cv::Rect rect;      // the crop, clipped to the image
  double centrality;  // distance of the projected centroid from the image centre / diagonal
};

// Where `region` appears in an image taken by `camera` at T_model_camera: the bounding
// rectangle of its box's projected corners, widened by `margin` of its size and to at least
// `min_px`, clipped to the image. nullopt when the centroid is behind the camera or outside
// the image.
std::optional<Projection> project(const ChangeRegion& region, const PinholeCamera& camera,
                                  const Transform& T_model_camera, double margin, int min_px) {
  const Transform T_camera_model = T_model_camera.inverse();
  const std::optional<Eigen::Vector2d> c =
      camera.project(T_camera_model * region.centroid.cast<double>(), 0.05);
  if (!c) return std::nullopt;
  double u0 = c->x();
  double u1 = c->x();
  double v0 = c->y();
  double v1 = c->y();
  for (const Eigen::Vector3f& corner : region.box.corners()) {
    const Eigen::Vector3d pc = T_camera_model * corner.cast<double>();
    if (pc.z() < 0.05) continue;  // behind: the centroid alone bounds that side
    const double u = camera.fx * pc.x() / pc.z() + camera.cx;
    const double v = camera.fy * pc.y() / pc.z() + camera.cy;
    u0 = std::min(u0, u);
    u1 = std::max(u1, u);
    v0 = std::min(v0, v);
    v1 = std::max(v1, v);
  }
  const double mu = std::max(margin * (u1 - u0), 0.5 * std::max(0.0, min_px - (u1 - u0)));
  const double mv = std::max(margin * (v1 - v0), 0.5 * std::max(0.0, min_px - (v1 - v0)));
  const auto clampi = [](double x, int hi) {
    return static_cast<int>(std::clamp(std::lround(x), 0L, static_cast<long>(hi)));
  };
  const int x0 = clampi(u0 - mu, camera.width);
  const int x1 = clampi(u1 + mu, camera.width);
  const int y0 = clampi(v0 - mv, camera.height);
  const int y1 = clampi(v1 + mv, camera.height);
  if (x1 <= x0 || y1 <= y0) return std::nullopt;
  const double du = c->x() - camera.cx;
  const double dv = c->y() - camera.cy;
  const double diagonal = std::hypot(camera.width, camera.height);
  return Projection{cv::Rect(x0, y0, x1 - x0, y1 - y0), std::hypot(du, dv) / diagonal};
}

ImageCrop crop(const cv::Mat& bgr, const cv::Rect& rect) {
  ImageCrop c;
  const cv::Rect inside = rect & cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (inside.area() > 0) c.bgr = bgr(inside).clone();
  c.rect = inside;
  return c;
}

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double cosine = std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0);
  return std::acos(cosine) * 180.0 / std::numbers::pi;
}

}  // namespace

void ChangeDetector::add_evidence(ChangeRegion& region, const Scan& scan,
                                  const Transform& T_model_robot) const {
  const Eigen::Vector3d centroid = region.centroid.cast<double>();
  // The current image: the one whose centre the region lies nearest to.
  std::optional<Eigen::Vector3d> current_camera;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < scan.images.size(); ++i) {
    const ScanImage& img = scan.images[i];
    if (img.bgr.empty()) continue;
    const Transform T_model_camera = T_model_robot * img.T_robot_camera;
    const std::optional<Projection> p =
        project(region, img.camera, T_model_camera, params_.crop_margin, params_.min_crop_px);
    if (!p || p->centrality >= best) continue;
    best = p->centrality;
    region.current_crop = crop(img.bgr, p->rect);
    region.current_crop.scan_id = scan.id;
    region.current_crop.image_index = static_cast<int>(i);
    current_camera = T_model_camera.translation();
  }
  const Eigen::Vector3d viewer =
      current_camera.value_or((T_model_robot * scan.sensor_origin).eval());
  const Eigen::Vector3d to_region = centroid - viewer;

  // The reference image from the most similar viewpoint: the smallest angle between the
  // two lines of sight to the centroid, plus a distance mismatch term (|log ratio| as if
  // radians x 0.7: half or twice the distance counts like 28 degrees), among the views that
  // see the centroid unoccluded by reference surfaces.
  const auto reach = static_cast<double>(region.box.half_extents.norm());
  best = std::numeric_limits<double>::infinity();
  for (const ReferenceView& view : views_) {
    if (view.bgr.empty()) continue;
    const std::optional<Projection> p =
        project(region, view.camera, view.T_model_camera, params_.crop_margin, params_.min_crop_px);
    if (!p) continue;
    const Eigen::Vector3d from = view.T_model_camera.translation();
    const Eigen::Vector3d sight = centroid - from;
    if (visibility_ != nullptr &&
        !visibility_->line_of_sight(from.cast<float>(), region.centroid,
                                    reach + visibility_->params().voxel_size)) {
      continue;
    }
    const double angle = angle_deg(sight, to_region);
    const double score = angle * std::numbers::pi / 180.0 +
                         0.7 * std::abs(std::log(sight.norm() / std::max(to_region.norm(), 1e-6)));
    if (score >= best) continue;
    best = score;
    region.reference_crop = crop(view.bgr, p->rect);
    region.reference_crop.scan_id = view.scan_id;
    region.reference_crop.image_index = view.image_index;
    region.reference_crop.view_angle_deg = angle;
  }
}

}  // namespace patrol
