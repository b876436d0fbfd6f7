#include "core/cloud/transform.hpp"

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

}  // namespace patrol
