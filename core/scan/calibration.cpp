#include "core/scan/calibration.hpp"

#include <numbers>

namespace patrol {
namespace {
double rad(double deg) { return deg * std::numbers::pi / 180.0; }
}  // namespace

Transform Calibration::default_T_pantilt_camera(double height_m) {
  // Optical frame axes expressed in the head frame: z_cam = x_head (forward),
  // x_cam = -y_head (right), y_cam = -z_head (down).
  Eigen::Matrix3d R_head_camera;
  R_head_camera << 0, 0, 1,  //
      -1, 0, 0,              //
      0, -1, 0;
  Transform T = Transform::Identity();
  T.linear() = R_head_camera;
  T.translation() = Eigen::Vector3d(0.0, 0.0, height_m);
  return T;
}

Transform T_base_head(double pan_deg, double tilt_deg) {
  Transform T = Transform::Identity();
  T.linear() = (Eigen::AngleAxisd(rad(pan_deg), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rad(tilt_deg), Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  return T;
}

Transform T_robot_laser(const Calibration& calib, double pan_deg, double tilt_deg) {
  return calib.T_robot_pantilt * T_base_head(pan_deg, tilt_deg) * calib.T_pantilt_laser;
}

Transform T_robot_camera(const Calibration& calib, double pan_deg, double tilt_deg) {
  return calib.T_robot_pantilt * T_base_head(pan_deg, tilt_deg) * calib.T_pantilt_camera;
}

}  // namespace patrol
