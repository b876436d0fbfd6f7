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

namespace {

/// The RGB-D depth at a keypoint: the pixel's reading, unless it is missing or the 3x3
/// neighbourhood straddles an occlusion edge.
std::optional<double> rgbd_depth(const cv::Mat& depth_m, const cv::Point2f& pt,
                                 double max_spread_m) {
  const int x = static_cast<int>(std::lround(pt.x));
  const int y = static_cast<int>(std::lround(pt.y));
  if (x < 0 || y < 0 || x >= depth_m.cols || y >= depth_m.rows) return std::nullopt;
  const float d = depth_m.at<float>(y, x);
  if (!(d > 0.0F)) return std::nullopt;
  float lo = d, hi = d;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int xx = std::clamp(x + dx, 0, depth_m.cols - 1);
      const int yy = std::clamp(y + dy, 0, depth_m.rows - 1);
      const float v = depth_m.at<float>(yy, xx);
      if (!(v > 0.0F)) return std::nullopt;  // a hole next to it: an edge or a shadow
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  if (double{hi - lo} > max_spread_m) return std::nullopt;
  return double{d};
}

}  // namespace

ScanFeatures extract_features(const Scan& scan, const FeatureParams& params) {
  validate_scan(scan);
  cv::Ptr<cv::SIFT> sift =
      cv::SIFT::create(params.max_features_per_image, params.octave_layers,
                       params.contrast_threshold, params.edge_threshold, params.sigma);
  ScanFeatures out;
  out.scan_id = scan.id;
  std::vector<cv::Mat> blocks;
  for (std::size_t k = 0; k < scan.images.size(); ++k) {
    const ScanImage& im = scan.images[k];
    cv::Mat grey;
    cv::cvtColor(im.bgr, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    sift->detectAndCompute(grey, cv::noArray(), kps, desc);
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
        z = rgbd_depth(im.depth_m, kp.pt, params.rgbd_max_depth_spread_m);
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
    out.descriptors.create(0, 128, CV_32F);
  } else {
    cv::vconcat(blocks, out.descriptors);
  }
  return out;
}

}  // namespace patrol
