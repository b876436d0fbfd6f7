#pragma once

// The simulated robot as the daemon owns it: the scene, the world of the variant now in
// force, and the simulated rig (laser, pan-tilt, camera, odometry). One thread owns it
// (DESIGN.md Sec. 6, "one strand owns the hardware"): every acquisition, move and world
// switch is posted to that thread and runs to completion before the next, so two
// acquisitions never interleave however many jobs ask at once.

#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
#include <chrono>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/scan/calibration.hpp"
#include "core/scan/raw_scan.hpp"
#include "daemon/service/hardware.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/devices/device_error.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::daemon {

/// A request the simulation cannot serve (unknown variant, route or device); the message
/// names it and lists what exists.
class SimRequestError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct SimHardwareParams {
  std::filesystem::path scene;
  std::string variant = "reference";  ///< the world at start
  std::uint64_t seed = 1;             ///< sensor noise and odometry drift
  AcquisitionParams acquisition;      ///< how a stop is recorded (the paper's by default)
};

class SimHardware final : public Hardware {
 public:
  /// Loads the scene and builds the world of `params.variant` (SceneError, or
  /// SimRequestError for an unknown variant). Starts the hardware thread.
  explicit SimHardware(SimHardwareParams params);
  ~SimHardware() override;
  SimHardware(const SimHardware&) = delete;
  SimHardware& operator=(const SimHardware&) = delete;

  /// Drives to `pose` when given (else stays where the robot is) and records one stop
  /// on the hardware thread. `progress(what, done, total)` is called from that thread.
  /// Throws DeviceError when the laser or pan-tilt fails (fault injection); a failing
  /// camera ends the images (Acquired::camera_failure).
  Acquired acquire(const std::optional<RobotPose>& pose,
                   const AcquisitionProgress& progress = {}) override;
  const Calibration& calibration() const override { return params_.mounting; }
  std::string kind() const override { return "simulated"; }
  SimHardware* sim() override { return this; }

  /// Switches the world to `variant` (built on first use, then kept). SimRequestError
  /// for an unknown name. Waits for a running acquisition to end first.
  void set_variant(const std::string& variant);
  std::string variant() const;

  /// Makes `device` ("laser" or "camera") fail with `kind` on every use from now on, or
  /// work again (nullopt). SimRequestError for another device.
  void set_fault(const std::string& device, std::optional<DeviceErrorKind> kind);

  /// The poses of a route of the scene; SimRequestError naming the routes there are.
  std::vector<RobotPose> route(const std::string& name) const;

  const sim::Scene& scene() const { return scene_; }
  /// Scene, variants, routes, current variant and pose, faults: for /status and /sim/world.
  nlohmann::json describe() const;

 private:
  template <typename F>
  auto on_hardware_thread(F&& f) -> decltype(f()) {
    using R = decltype(f());
    std::packaged_task<R()> task(std::forward<F>(f));
    auto future = task.get_future();
    boost::asio::post(io_, [&task] { task(); });
    return future.get();
  }
  const sim::World& world_of(const std::string& variant);  // hardware thread only
  void make_rig(const std::string& variant);               // hardware thread only

  SimHardwareParams config_;
  sim::Scene scene_;
  sim::SimRigParams params_;
  std::map<std::string, std::unique_ptr<sim::World>> worlds_;
  std::unique_ptr<sim::SimRig> rig_;
  std::uint64_t rigs_made_ = 0;
  std::uint64_t stops_ = 0;

  mutable std::mutex state_mutex_;  // guards the copies below, read from API threads
  std::string variant_;
  std::optional<RobotPose> pose_;
  sim::FaultInjection faults_;

  boost::asio::io_context io_{1};
  std::optional<boost::asio::executor_work_guard<boost::asio::io_context::executor_type>> work_;
  std::thread thread_;
};

}  // namespace patrol::daemon
