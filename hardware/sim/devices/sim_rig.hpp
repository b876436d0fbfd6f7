#pragma once

#include <cstdint>
#include <optional>

#include "core/scan/calibration.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/devices/camera.hpp"
#include "hardware/devices/clock.hpp"
#include "hardware/devices/device_error.hpp"
#include "hardware/devices/laser_scanner.hpp"
#include "hardware/devices/odometry.hpp"
#include "hardware/sim/devices/sim_pan_tilt.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::sim {

/// A SICK LMS 200 (paper Sec. VI-A) as the simulation models it.
struct LaserModel {
  /// Field of view, degrees: 100 (at 0.25, 0.5 or 1 deg) or 180 (at 0.5 or 1 deg).
  double fov_deg = 100.0;
  double step_deg = 0.25;  ///< angular resolution, degrees (paper: 0.25)
  /// The mirror turns at 75 Hz; one turn gives a full line at 1 deg resolution, finer
  /// resolutions interlace 2 (0.5 deg) or 4 (0.25 deg) turns, so a line at 0.25 deg
  /// takes 4/75 s (the real device's behaviour).
  double mirror_hz = 75.0;
  double max_range_m = 8.0;     ///< mm mode (8.191 m code range, 8 m specified)
  double range_sigma_m = 0.01;  ///< range noise, standard deviation (datasheet: ~1 cm)
  double min_range_m = 0.0;     ///< no return closer than this

  int beams() const;
  double line_rate_hz() const;
  double first_angle_deg() const { return -0.5 * fov_deg; }
  /// Throws std::invalid_argument unless (fov, step) is a mode the LMS 200 has
  /// (100 deg at 0.25/0.5/1 deg, 180 deg at 0.5/1 deg) and the ranges make sense.
  void validate() const;
};

/// Camera sensor timing and image formation (intrinsics come from the rig mounting).
struct CameraModel {
  double frame_rate_hz = 15.0;  ///< frames are exposed at multiples of 1/rate
  RenderOptions render;         ///< noise, gamma, exposure; the seed is set per frame
};

/// Odometry drift: each move between stops adds Gaussian errors proportional to it.
struct OdometryModel {
  double translation_sigma_per_m = 0.02;  ///< m of error per m driven (2 %)
  double yaw_sigma_per_rad = 0.02;        ///< rad of error per rad turned
  double yaw_sigma_per_m = 0.005;         ///< rad of heading error per m driven
};

/// Failures the simulated devices can be told to produce (for tests of error paths).
struct FaultInjection {
  std::optional<DeviceErrorKind> laser;   ///< every laser read throws this
  std::optional<DeviceErrorKind> camera;  ///< every grab throws this
};

struct SimRigParams {
  LaserModel laser;
  PanTiltModel pantilt;
  CameraModel camera;
  OdometryModel odometry;
  /// The true mounting of the sensors (what the simulated devices use); a dataset stores
  /// it as the rig's calibration.
  Calibration mounting;
  std::uint64_t seed = 1;  ///< every random draw derives from it: same seed, same data
};

class SimRig;

/// The simulated LMS 200: ray casts the world from the laser's pose at each line's time.
/// A beam whose surface lies beyond max_range_m (after noise), that hits nothing, or that
/// meets a window (glass sends the beam away instead of back) has no return (kMaxRange,
/// the LMS's "no object within range" code). Ground truth object ids are set for returns
/// and windows; -1 elsewhere. All beams of a line are measured at the line's stamp (the
/// real device interlaces 4 mirror turns at 0.25 deg, 53 ms, a simplification).
class SimLaser final : public LaserScanner {
 public:
  explicit SimLaser(SimRig& rig) : rig_(rig) {}
  LaserScannerInfo info() const override;
  void start() override;
  void stop() override { streaming_ = false; }
  LaserLine read_line(double timeout_s) override;
  /// The line measured at time t (ray casts at the pan-tilt's true position then).
  LaserLine measure(double t_s, std::uint64_t line_index) const;

 private:
  SimRig& rig_;
  bool streaming_ = false;
  std::uint64_t next_line_ = 0;
};

/// The simulated camera: renders the world from the camera's pose at exposure time.
class SimCamera final : public Camera {
 public:
  explicit SimCamera(SimRig& rig) : rig_(rig) {}
  int width() const override;
  int height() const override;
  CameraFrame grab(double timeout_s) override;

 private:
  SimRig& rig_;
};

/// Odometry that drifts by OdometryModel on every move of the robot.
class SimOdometry final : public OdometrySource {
 public:
  explicit SimOdometry(SimRig& rig) : rig_(rig) {}
  OdometrySample read() override;

 private:
  SimRig& rig_;
};

/// The simulated robot: clock, pose in the world and its four devices. Not copyable
/// (the devices refer to it). Everything runs on one thread on simulated time.
class SimRig {
 public:
  SimRig(const World& world, SimRigParams params);
  SimRig(const SimRig&) = delete;
  SimRig& operator=(const SimRig&) = delete;

  /// Puts the robot at `T_world_robot` (it drove there); odometry integrates the move
  /// with drift. The first call starts odometry at identity.
  void teleport(const Transform& T_world_robot);
  const Transform& true_pose() const { return T_world_robot_; }
  const Transform& odometry_pose() const { return T_odom_robot_; }
  std::uint64_t stops() const { return stops_; }

  SimClock& clock() { return clock_; }
  SimPanTilt& pantilt() { return pantilt_; }
  SimLaser& laser() { return laser_; }
  SimCamera& camera() { return camera_; }
  SimOdometry& odometry() { return odometry_; }
  AcquisitionDevices devices() { return {laser_, pantilt_, camera_, odometry_, clock_}; }

  const World& world() const { return world_; }
  const SimRigParams& params() const { return params_; }
  FaultInjection& faults() { return faults_; }

 private:
  friend class SimLaser;
  friend class SimCamera;
  friend class SimOdometry;
  const World& world_;
  SimRigParams params_;
  SimClock clock_;
  SimPanTilt pantilt_;
  SimLaser laser_;
  SimCamera camera_;
  SimOdometry odometry_;
  FaultInjection faults_;
  Transform T_world_robot_ = Transform::Identity();
  Transform T_odom_robot_ = Transform::Identity();
  std::uint64_t stops_ = 0;
};

/// A 64-bit hash of (a, b): seeds for independent, order-free random streams.
std::uint64_t mix_seed(std::uint64_t a, std::uint64_t b);

}  // namespace patrol::sim
