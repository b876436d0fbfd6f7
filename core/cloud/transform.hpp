#pragma once

#include <Eigen/Geometry>

#include "core/cloud/point_cloud.hpp"

namespace patrol {

/// Rigid transforms are Eigen isometries named by their frames, T_to_from: a point p
/// in frame `from` is T_to_from * p in frame `to` (e.g. T_map_scan, T_robot_laser).
using Transform = Eigen::Isometry3d;

/// `cloud` with every position mapped by T_to_from; colours and fields are unchanged.
PointCloud transformed(const PointCloud& cloud, const Transform& T_to_from);

/// Maps every position of `cloud` in place.
void transform_in_place(PointCloud& cloud, const Transform& T_to_from);

/// The planar robot pose (x, y in metres, yaw in radians about +z) as a 3D transform.
Transform planar_pose(double x, double y, double yaw);

/// The angle of T's rotation, degrees in [0, 180].
double rotation_angle_deg(const Transform& T);

/// How far `estimate` is from `truth`: the translation (metres) and rotation angle
/// (degrees) of truth^-1 * estimate.
struct PoseError {
  double translation_m = 0.0;
  double rotation_deg = 0.0;
};
PoseError pose_error(const Transform& estimate, const Transform& truth);

}  // namespace patrol
