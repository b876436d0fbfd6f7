#include "core/features/scan_features.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace patrol {

std::size_t ScanFeatures::count_with_position() const {
  return static_cast<std::size_t>(std::count(has_position.begin(), has_position.end(), 1));
}

void validate_scan(const Scan& scan) {
  const std::string who = "scan '" + scan.id + "': ";
  if (scan.images.empty()) {
    throw InvalidScanError(ScanInputProblem::kNoImages,
                           who + "has no image, so it has no visual features to register by");
  }
  if (scan.points.empty()) {
    throw InvalidScanError(ScanInputProblem::kNoPoints, who + "has no laser points");
  }
  for (std::size_t k = 0; k < scan.images.size(); ++k) {
    const ScanImage& im = scan.images[k];
    const std::string which = who + "image " + std::to_string(k) + " ";
    if (im.bgr.empty() || im.bgr.type() != CV_8UC3) {
      throw InvalidScanError(ScanInputProblem::kBadImageType,
                             which + "is not an 8-bit 3-channel BGR image");
    }
    if (im.bgr.cols != im.camera.width || im.bgr.rows != im.camera.height) {
      throw InvalidScanError(ScanInputProblem::kImageSizeMismatch,
                             which + "is " + std::to_string(im.bgr.cols) + "x" +
                                 std::to_string(im.bgr.rows) + " but its camera is " +
                                 std::to_string(im.camera.width) + "x" +
                                 std::to_string(im.camera.height));
    }
    if (!im.depth_m.empty()) {
      if (im.depth_m.type() != CV_32F) {
        throw InvalidScanError(ScanInputProblem::kBadImageType,
                               which + "has a depth image that is not CV_32F metres");
      }
      if (im.depth_m.size() != im.bgr.size()) {
        throw InvalidScanError(ScanInputProblem::kImageSizeMismatch,
                               which + "has a depth image of another size than its colour");
      }
    }
  }
}

std::vector<RangePixel> project_points(const PointCloud& points_robot, const ScanImage& image,
                                       double min_depth_m) {
  const Transform T_camera_robot = image.T_robot_camera.inverse();
  std::vector<RangePixel> out;
  out.reserve(points_robot.size() / 4);
  for (const auto& p : points_robot.positions) {
    const Eigen::Vector3d pc = T_camera_robot * p.cast<double>();
    if (const auto px = image.camera.project(pc, min_depth_m)) out.push_back({*px, pc.z()});
  }
  return out;
}

cv::Mat compact_descriptors(const cv::Mat& d) {
  if (d.empty() || d.type() != CV_32F) return d;
  cv::Mat bytes;
  d.convertTo(bytes, CV_8U);  // rounds and saturates
  cv::Mat back;
  bytes.convertTo(back, CV_32F);
  return cv::norm(back, d, cv::NORM_INF) == 0.0 ? bytes : d;
}

namespace {

/// The RGB-D depth at a keypoint: the median of the nearest surface's readings in the
/// window around it (FeatureParams::rgbd_*), or nullopt when the window has none.
std::optional<double> rgbd_depth(const cv::Mat& depth_m, const cv::Point2f& pt,
                                 const FeatureParams& params) {
  const int x = static_cast<int>(std::lround(pt.x));
  const int y = static_cast<int>(std::lround(pt.y));
  const int r = params.rgbd_window_radius_px;
  std::vector<float> v;
  for (int yy = std::max(0, y - r); yy <= std::min(depth_m.rows - 1, y + r); ++yy) {
    for (int xx = std::max(0, x - r); xx <= std::min(depth_m.cols - 1, x + r); ++xx) {
      const float d = depth_m.at<float>(yy, xx);
      if (d > 0.0F) v.push_back(d);
    }
  }
  if (v.empty()) return std::nullopt;
  const float lo = *std::min_element(v.begin(), v.end());
  const auto limit = static_cast<float>(double{lo} * (1.0 + params.rgbd_surface_tolerance));
  std::erase_if(v, [&](float d) { return d > limit; });
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return double{v[v.size() / 2]};
}

}  // namespace

ScanFeatures extract_features(const Scan& scan, const FeatureParams& params) {
  validate_scan(scan);
  if (params.sift_max_width_px < 0 || params.max_features_per_scan < 0) {
    throw std::invalid_argument(
        "FeatureParams: sift_max_width_px and max_features_per_scan "
        "must not be negative");
  }
  const int per_image =
      params.max_features_per_scan == 0
          ? 0
          : (params.max_features_per_scan + static_cast<int>(scan.images.size()) - 1) /
                static_cast<int>(scan.images.size());
  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(per_image, params.octave_layers, params.contrast_threshold,
                       params.edge_threshold, params.sigma);
  ScanFeatures out;
  out.scan_id = scan.id;
  std::vector<cv::Mat> blocks;
  for (std::size_t k = 0; k < scan.images.size(); ++k) {
    const ScanImage& im = scan.images[k];
    cv::Mat grey;
    cv::cvtColor(im.bgr, grey, cv::COLOR_BGR2GRAY);
    const double scale = params.sift_max_width_px > 0 && grey.cols > params.sift_max_width_px
                             ? static_cast<double>(params.sift_max_width_px) / grey.cols
                             : 1.0;
    if (scale != 1.0) cv::resize(grey, grey, {}, scale, scale, cv::INTER_AREA);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    sift->detectAndCompute(grey, cv::noArray(), kps, desc);
    if (scale != 1.0) {
      // Pixel centres: resized pixel i covers full pixels [i/s, (i+1)/s).
      const auto inv = static_cast<float>(1.0 / scale);
      for (auto& kp : kps) {
        kp.pt = {(kp.pt.x + 0.5F) * inv - 0.5F, (kp.pt.y + 0.5F) * inv - 0.5F};
        kp.size *= inv;
      }
    }
    if (kps.empty()) continue;
    blocks.push_back(desc);

    // Sec. III-C: laser scans get keypoint depth by interpolation of the projected points.
    std::optional<DepthInterpolator> interp;
    if (im.depth_m.empty()) {
      interp.emplace(project_points(scan.points, im, params.min_depth_m), im.bgr, params.depth);
    }
    for (const auto& kp : kps) {
      std::optional<double> z;
      if (interp) {
        z = interp->depth_at({kp.pt.x, kp.pt.y});
      } else {
        z = rgbd_depth(im.depth_m, kp.pt, params);
      }
      out.pixels.emplace_back(kp.pt.x, kp.pt.y);
      out.image_index.push_back(static_cast<std::uint16_t>(k));
      if (z) {
        const Eigen::Vector3d pc = im.camera.unproject(kp.pt.x, kp.pt.y, *z);
        out.positions.push_back((im.T_robot_camera * pc).cast<float>());
        out.has_position.push_back(1);
      } else {
        out.positions.emplace_back(Eigen::Vector3f::Zero());
        out.has_position.push_back(0);
      }
    }
  }
  if (blocks.empty()) {
    out.descriptors.create(0, 128, CV_8U);
  } else {
    cv::Mat all;
    cv::vconcat(blocks, all);
    out.descriptors = compact_descriptors(all);
  }
  return out;
}

}  // namespace patrol
