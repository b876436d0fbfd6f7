#pragma once

#include "core/cloud/transform.hpp"

namespace patrol {

/// The robot's odometry pose at one instant.
struct OdometrySample {
  Transform T_odom_robot = Transform::Identity();
  double stamp_s = 0.0;
};

/// Wheel (or any dead-reckoning) odometry. Throws DeviceError on device failures.
class OdometrySource {
 public:
  virtual ~OdometrySource() = default;
  virtual OdometrySample read() = 0;
};

}  // namespace patrol
