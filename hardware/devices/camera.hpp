#pragma once

#include <opencv2/core/mat.hpp>

#include "core/camera/pinhole_camera.hpp"

namespace patrol {

/// One colour image with the time it was exposed.
struct CameraFrame {
  cv::Mat bgr;           ///< CV_8UC3
  double stamp_s = 0.0;  ///< seconds, on the device clock
};

/// A colour camera. grab() returns a frame exposed after the call (never a stale
/// buffered one), so an image taken after a pan-tilt move shows the new view.
/// Throws DeviceError on device failures.
class Camera {
 public:
  virtual ~Camera() = default;
  /// The image size the camera delivers (intrinsics come from the calibration).
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual CameraFrame grab(double timeout_s) = 0;
};

}  // namespace patrol
