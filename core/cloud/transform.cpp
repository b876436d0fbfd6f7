#include "core/cloud/transform.hpp"

#include <numbers>

namespace patrol {

void transform_in_place(PointCloud& cloud, const Transform& T_to_from) {
  const Eigen::Isometry3f T = T_to_from.cast<float>();
  for (auto& p : cloud.positions) p = T * p;
}

PointCloud transformed(const PointCloud& cloud, const Transform& T_to_from) {
  PointCloud out = cloud;
  transform_in_place(out, T_to_from);
  return out;
}

Transform planar_pose(double x, double y, double yaw) {
  Transform T = Transform::Identity();
  T.translation() = Eigen::Vector3d(x, y, 0.0);
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return T;
}

double rotation_angle_deg(const Transform& T) {
  // Through the quaternion (Eigen's AngleAxis), exact also for small angles where the
  // trace formula loses half the digits.
  return Eigen::AngleAxisd(T.linear()).angle() * 180.0 / std::numbers::pi;
}

PoseError pose_error(const Transform& estimate, const Transform& truth) {
  const Transform E = truth.inverse() * estimate;
  return {E.translation().norm(), rotation_angle_deg(E)};
}

}  // namespace patrol
