#pragma once

// An oriented box (a change region's extent, DESIGN.md Sec. 3 "Change regions") and its
// JSON form, apart from the regions' image evidence so that storage and the API can use
// it without OpenCV.

#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>

namespace patrol {

/// A box with arbitrary orientation: centre + axes (columns, right-handed, unit) * half
/// extents.
struct OrientedBox {
  Eigen::Vector3f centre = Eigen::Vector3f::Zero();
  Eigen::Matrix3f axes = Eigen::Matrix3f::Identity();  ///< columns: largest extent first
  Eigen::Vector3f half_extents = Eigen::Vector3f::Zero();

  /// The eight corners.
  std::array<Eigen::Vector3f, 8> corners() const;
  bool contains(const Eigen::Vector3f& p, float margin = 0.0F) const;
  /// Full edge lengths, largest first.
  Eigen::Vector3f size() const { return 2.0F * half_extents; }
};

/// The box of `points`: centre and axes by principal component analysis (the axes are
/// the eigenvectors of the covariance, largest first), extents the points' span along
/// each. Fewer than 3 points, or collinear ones, still give a valid (thin) box; an empty
/// span gives a zero box.
OrientedBox oriented_box(std::span<const Eigen::Vector3f> points);

/// An oriented box as JSON, model frame, metres: centre, half_extents, size (full edge
/// lengths), axes (the three unit axes, largest extent first), rotation_row_major (the
/// 3x3 matrix whose columns are the axes: model = centre + R * local) and quaternion_wxyz
/// (the same rotation, w >= 0).
nlohmann::json to_json(const OrientedBox& box);
/// The box of to_json(OrientedBox), or of its older form (centre, axes, size); nullopt
/// when `j` is not such a box (a missing or non-numeric field, axes not a rotation).
std::optional<OrientedBox> box_from_json(const nlohmann::json& j);

}  // namespace patrol
