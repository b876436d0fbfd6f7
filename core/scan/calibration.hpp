#pragma once

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/transform.hpp"

namespace patrol {

/// The rig's kinematics: where the pan-tilt sits on the robot and where the laser and the
/// camera sit on the pan-tilt's moving head.
///
/// Frames: robot (x forward, y left, z up, on the floor); pan-tilt base (fixed on the
/// robot, pan axis = its z, tilt axis = its y at pan 0); pan-tilt head (the base rotated
/// by Rz(pan) * Ry(tilt), so positive tilt turns x downwards); laser (see LaserLine);
/// camera (OpenCV optical frame: x right, y down, z forward).
struct Calibration {
  /// The pan-tilt base in the robot frame. Default: 1 m above the floor, on the robot's
  /// centre (the paper's P3-AT carries the unit about that high, Fig. 5).
  Transform T_robot_pantilt = Transform(Eigen::Translation3d(0.0, 0.0, 1.0));
  /// The laser in the head frame. Default: centred on the tilt axis, scan plane = the
  /// head's x-y plane.
  Transform T_pantilt_laser = Transform::Identity();
  /// The camera in the head frame. Default: 0.2 m above the laser looking along the
  /// head's x axis (paper Sec. VI-A: optical axes about 0.2 m apart).
  Transform T_pantilt_camera = default_T_pantilt_camera(0.2);
  /// Default: 1280 x 960 (paper Sec. VI-A) with a 70 degree horizontal field of view
  /// (the paper does not give the lens; 70 degrees makes the seven images 30 degrees
  /// apart overlap by more than half).
  PinholeCamera camera = PinholeCamera::from_fov(1280, 960, 70.0 * 3.14159265358979323846 / 180.0);

  /// A camera looking along the head's x axis, `height_m` above the head origin.
  static Transform default_T_pantilt_camera(double height_m);
};

/// Rz(pan) * Ry(tilt): the pan-tilt head in the base frame at the given angles.
Transform T_base_head(double pan_deg, double tilt_deg);

/// The laser in the robot frame at pan-tilt position (pan, tilt).
Transform T_robot_laser(const Calibration& calib, double pan_deg, double tilt_deg);

/// The camera in the robot frame at pan-tilt position (pan, tilt).
Transform T_robot_camera(const Calibration& calib, double pan_deg, double tilt_deg);

}  // namespace patrol
