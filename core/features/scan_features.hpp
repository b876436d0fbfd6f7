#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/depth/depth_interpolation.hpp"
#include "core/scan/scan.hpp"

namespace patrol {

/// What is wrong with a scan handed to feature extraction or registration.
enum class ScanInputProblem {
  kNoImages,          ///< the scan has no image: no visual features, no registration
  kNoPoints,          ///< the scan has no laser (or depth) points
  kBadImageType,      ///< an image is not 8-bit BGR (CV_8UC3), or a depth is not CV_32F
  kImageSizeMismatch  ///< an image or depth does not have its camera's width x height
};

/// A scan that cannot be processed, with the problem named (a device or user error).
class InvalidScanError : public std::invalid_argument {
 public:
  InvalidScanError(ScanInputProblem problem, const std::string& what)
      : std::invalid_argument(what), problem_(problem) {}
  ScanInputProblem problem() const { return problem_; }

 private:
  ScanInputProblem problem_;
};

/// Throws InvalidScanError unless `scan` has points and well-formed images.
void validate_scan(const Scan& scan);

struct FeatureParams {
  // SIFT (Lowe), OpenCV's defaults, which are Lowe's.
  /// At most this many keypoints per scan, shared evenly by its images, the strongest of
  /// each image by DoG response (0: all SIFT finds). Not in the paper: the seven 1280x960
  /// images of a scan of a textured room give ~50 000, matching cost grows with the count,
  /// and a few hundred correspondences already fix the pose (docs/registration.md).
  int max_features_per_scan = 7000;
  /// Images wider than this are reduced (area averaging) to this width before SIFT, the
  /// keypoints mapped back to full-image pixels (0: never). OpenCV's SIFT doubles its input
  /// first (Lowe's octave -1), so halving a 1280x960 image is SIFT from octave 0 of the
  /// full image: a quarter of the work, only the finest scale lost; the keypoint positions
  /// stay sub-pixel (docs/registration.md measures both). Pixels.
  int sift_max_width_px = 640;
  int octave_layers = 3;             ///< scales per octave
  double contrast_threshold = 0.04;  ///< DoG contrast threshold (image units 0..1)
  double edge_threshold = 10.0;      ///< principal curvature ratio
  double sigma = 1.6;                ///< base Gaussian blur, pixels
  /// Depth at keypoints of laser scans (Sec. III-C): PLIC by default.
  DepthInterpolationParams depth;
  /// RGB-D: a keypoint's depth is read in a (2r+1)^2 window, since SIFT keypoints sit on
  /// corners and edges, where depth cameras often have holes. Pixels.
  int rgbd_window_radius_px = 2;
  /// RGB-D: of the window's readings only the nearest surface counts (depths within this
  /// fraction of the window's minimum, ~3x a Kinect's relative noise): at an occlusion
  /// edge a corner belongs to the foreground outline. Its median is the keypoint depth.
  double rgbd_surface_tolerance = 0.03;
  /// Projected laser points nearer than this to the camera are ignored. Metres.
  double min_depth_m = 0.05;
};

/// The visual features of one scan, pooled over its images (Sec. III-A/B): one row of
/// `descriptors` per keypoint, and per keypoint its image, pixel and (if it has laser
/// support) its 3D position in the robot frame.
struct ScanFeatures {
  std::string scan_id;
  /// n x 128 (SIFT): CV_8U when every entry is an integer 0..255 (OpenCV's SIFT rounds
  /// them so; a quarter of the memory, exactly), else CV_32F.
  cv::Mat descriptors;
  std::vector<Eigen::Vector2f> pixels;     ///< keypoint position in its image, pixels
  std::vector<std::uint16_t> image_index;  ///< index into Scan::images
  std::vector<Eigen::Vector3f> positions;  ///< robot frame, metres; valid if has_position
  std::vector<std::uint8_t> has_position;  ///< 1 where the keypoint has a 3D position

  std::size_t size() const { return pixels.size(); }
  std::size_t count_with_position() const;
};

/// SIFT on every image of `scan`, each keypoint given a 3D position in the robot frame:
/// from the depth image for RGB-D images, else by interpolating the scan's points
/// projected into the image (params.depth.method, PLIC by default). Throws
/// InvalidScanError for a malformed scan.
ScanFeatures extract_features(const Scan& scan, const FeatureParams& params = {});

/// `d` as CV_8U if that holds every entry exactly (integers 0..255), else `d` unchanged.
cv::Mat compact_descriptors(const cv::Mat& d);

/// The scan's points projected into `image` as range pixels (camera-frame depth); points
/// behind the camera or outside the image are dropped.
std::vector<RangePixel> project_points(const PointCloud& points_robot, const ScanImage& image,
                                       double min_depth_m = 0.05);

}  // namespace patrol
