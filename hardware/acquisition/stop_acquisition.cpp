#include "hardware/acquisition/stop_acquisition.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "hardware/devices/device_error.hpp"

namespace patrol {
namespace {

/// How long a move of `distance_deg` at `speed_deg_s` may take before it counts as failed.
double move_timeout(double distance_deg, double speed_deg_s, const AcquisitionParams& params) {
  return std::abs(distance_deg) / std::max(speed_deg_s, 1e-3) * 1.5 + params.move_timeout_margin_s;
}

/// Drives the unit to (pan, tilt) at the positioning speed and waits for it.
void position(PanTilt& pt, double pan_deg, double tilt_deg, const AcquisitionParams& params) {
  const PanTiltLimits lim = pt.limits();
  const double speed =
      std::min({params.move_speed_deg_s, lim.max_pan_speed_deg_s, lim.max_tilt_speed_deg_s});
  pt.set_speed(params.move_speed_deg_s, params.move_speed_deg_s);
  const PanTiltSample now = pt.position();
  const double distance =
      std::max(std::abs(pan_deg - now.pan_deg), std::abs(tilt_deg - now.tilt_deg));
  pt.move_to_and_wait(pan_deg, tilt_deg, move_timeout(distance, speed, params));
}

/// One tilting sweep (paper Sec. VI-B): lines and pan-tilt positions as they come.
RawSweep sweep(const AcquisitionDevices& dev, double pan_deg, const AcquisitionParams& params) {
  RawSweep s;
  s.pan_deg = pan_deg;
  s.tilt_from_deg = params.tilt_from_deg;
  s.tilt_to_deg = params.tilt_to_deg;
  position(dev.pantilt, pan_deg, params.tilt_from_deg, params);

  const PanTiltLimits lim = dev.pantilt.limits();
  const double speed = std::min(params.sweep_tilt_speed_deg_s, lim.max_tilt_speed_deg_s);
  const double distance = params.tilt_to_deg - params.tilt_from_deg;
  const double deadline = dev.clock.now_s() + move_timeout(distance, speed, params);

  dev.pantilt.set_speed(params.move_speed_deg_s, params.sweep_tilt_speed_deg_s);
  // A position before the first line and one after the last bracket every line, so each
  // line's tilt is interpolated, never extrapolated.
  s.pantilt.push_back(dev.pantilt.position());
  dev.laser.start();
  try {
    dev.pantilt.move_to(pan_deg, params.tilt_to_deg);
    for (;;) {
      s.lines.push_back(dev.laser.read_line(params.line_timeout_s));
      const double now = dev.clock.now_s();
      if (now - s.pantilt.back().stamp_s < params.pantilt_poll_period_s) continue;
      s.pantilt.push_back(dev.pantilt.position());
      if (std::abs(s.pantilt.back().tilt_deg - params.tilt_to_deg) <= params.arrival_tolerance_deg)
        break;
      if (now > deadline) {
        throw DeviceError(DeviceErrorKind::kTimeout, "pan-tilt",
                          "sweep at pan " + std::to_string(pan_deg) + " deg did not reach tilt " +
                              std::to_string(params.tilt_to_deg) + " deg (at " +
                              std::to_string(s.pantilt.back().tilt_deg) + " deg)");
      }
    }
  } catch (...) {
    dev.laser.stop();
    throw;
  }
  dev.laser.stop();
  return s;
}

}  // namespace

RawScan acquire_stop(const AcquisitionDevices& dev, const AcquisitionParams& params,
                     const AcquisitionProgress& progress, AcquisitionReport* report) {
  RawScan raw;
  raw.stamp_s = dev.clock.now_s();
  raw.T_odom_robot = dev.odometry.read().T_odom_robot;
  const int total = static_cast<int>(params.sweep_pans_deg.size() + params.image_pans_deg.size());
  int done = 0;
  for (double pan : params.sweep_pans_deg) {
    raw.sweeps.push_back(sweep(dev, pan, params));
    if (progress) progress("sweep", ++done, total);
  }
  for (double pan : params.image_pans_deg) {
    position(dev.pantilt, pan, params.image_tilt_deg, params);
    dev.clock.sleep_for(params.settle_s);
    CameraFrame frame;
    try {
      frame = dev.camera.grab(params.camera_timeout_s);
    } catch (const DeviceError& e) {
      if (!params.images_optional) throw;
      // Without the camera the stop is spatial only; the remaining images would each
      // wait out their timeout for nothing.
      if (report != nullptr) report->camera_failure = e;
      if (progress) progress("images skipped (camera failed)", total, total);
      break;
    }
    RawImage image;
    image.bgr = frame.bgr;
    image.stamp_s = frame.stamp_s;
    image.pantilt = dev.pantilt.position();  // the head is still: measured, not commanded
    raw.images.push_back(std::move(image));
    if (progress) progress("image", ++done, total);
  }
  return raw;
}

}  // namespace patrol
