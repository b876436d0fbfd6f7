#pragma once

// Ranges for the LMS 200 emulator from the simulated world (hardware/sim): each beam is
// cast from the laser's pose, given by the robot's pose, the rig's calibration and the
// pan-tilt angles at the moment of the scan, so a driver on the emulator sees what the
// simulated laser would.

#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <vector>

#include "core/cloud/transform.hpp"
#include "core/scan/calibration.hpp"
#include "hardware/emulators/lms200_emulator.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::emulators {

struct WorldLaserOptions {
  Calibration calibration;  ///< where the laser sits on the pan-tilt and the pan-tilt on the robot
  /// Farthest range returned, m; beyond it the beam has no return (the LMS in mm mode
  /// measures up to 8.182 m, 8 m specified).
  double max_range_m = 8.0;
  double range_sigma_m = 0.01;  ///< Gaussian range noise, standard deviation, m (datasheet ~1 cm)
  std::uint64_t seed = 1;       ///< noise seed
};

/// Pan and tilt, degrees (PanTiltSample's convention), at the time of a scan.
struct PanTiltAngles {
  double pan_deg = 0.0;
  double tilt_deg = 0.0;
};
using PanTiltAt = std::function<PanTiltAngles(const LmsScanRequest&)>;

/// The world seen by an emulated LMS 200. Thread-safe: the robot pose and the pan-tilt
/// source may be changed while the emulator's thread asks for ranges.
class WorldLaserView {
 public:
  WorldLaserView(std::shared_ptr<const sim::World> world, WorldLaserOptions options);

  void set_robot_pose(const Transform& T_world_robot);
  /// Fixed angles, or a function of the scan (e.g. a PTU emulator's position).
  void set_pantilt(PanTiltAngles angles);
  void set_pantilt(PanTiltAt pantilt);

  /// The ranges of one scan: metres, NaN for no return (nothing within max_range_m, or a
  /// window: glass sends the beam away).
  std::vector<double> ranges(const LmsScanRequest& request);
  /// A range callback for LmsEmulatorOptions::ranges; this view must outlive the emulator.
  LmsRangeSource source();

 private:
  std::shared_ptr<const sim::World> world_;
  WorldLaserOptions options_;
  std::mutex mutex_;
  Transform T_world_robot_ = Transform::Identity();
  PanTiltAt pantilt_;
  std::mt19937_64 rng_;
};

}  // namespace patrol::emulators
