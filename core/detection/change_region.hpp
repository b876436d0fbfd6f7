#pragma once

// What detection reports: per-point labels and change regions (DESIGN.md Sec. 3, "Change
// regions"), with the geometry an operator needs and the image evidence.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/detection/oriented_box.hpp"

namespace patrol {

/// The outcome for one current point; the numbers are the difference cloud's
/// scalar_label values.
enum class PointLabel : std::uint8_t {
  kUnchanged = 0,  ///< explained by the reference model in space and colour
  kAppeared = 1,   ///< spatially unexplained, in space the reference observed (Sec. V-A)
  kColour = 2,     ///< spatially explained, colour unexplained (Sec. V-B)
  /// Spatially explained, but its ray went through a reference surface that is gone: the
  /// point is seen where something used to hide it.
  kDisappeared = 3,
  /// Spatially unexplained in space the reference never observed: no evidence either
  /// way, never part of a region.
  kUnknown = 4,
  kInvalid = 5,  ///< non-finite coordinates
};
inline constexpr int kPointLabelCount = 6;
std::string_view to_string(PointLabel label);

enum class RegionKind : std::uint8_t {
  kAppeared = 0,     ///< something is where the reference saw free space
  kDisappeared = 1,  ///< a reference surface is gone (rays pass where it was)
  kColour = 2,       ///< the geometry is unchanged, the colour is not
};
inline constexpr int kRegionKindCount = 3;
std::string_view to_string(RegionKind kind);

/// One crop of one image that shows a region.
struct ImageCrop {
  cv::Mat bgr;           ///< CV_8UC3, empty when no image sees the region
  std::string scan_id;   ///< the scan the image belongs to
  int image_index = -1;  ///< which image of that scan
  cv::Rect rect;         ///< the crop in the full image, pixels
  /// Angle between this camera's and the current camera's line of sight to the region
  /// centroid, degrees (0 for the current image itself).
  double view_angle_deg = 0.0;
  bool empty() const { return bgr.empty(); }
};

/// A group of nearby high-difference points (or disappeared cells) of one kind.
struct ChangeRegion {
  RegionKind kind = RegionKind::kAppeared;
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();  ///< model frame, metres
  OrientedBox box;                                     ///< model frame
  /// Member points: the current points (appeared, colour) or the points where current
  /// rays crossed the vanished reference surface (disappeared).
  std::size_t point_count = 0;
  /// Difference score of the members (Sec. V: 1 - exp(-d^2) of the kind's NDT score;
  /// disappeared: the share of current rays through its cells that passed).
  float mean_score = 0.0F;
  float max_score = 0.0F;
  /// Scans whose detections make up this region (after fusion: all that saw it).
  std::vector<std::string> seen_by;
  /// Fusion: scans that observed the region's space and saw no change there.
  std::vector<std::string> contradicted_by;
  /// Fusion: seen by one pose only while others that observed the place did not see it
  /// (a person walking by); not an alarm.
  bool transient = false;
  ImageCrop current_crop;    ///< the current image that sees it best
  ImageCrop reference_crop;  ///< the reference image from the most similar viewpoint
  /// The members (capped, evenly subsampled), model frame; fusion re-boxes merged regions
  /// from them.
  std::vector<Eigen::Vector3f> points;
};

}  // namespace patrol
