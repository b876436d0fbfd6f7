#pragma once

// The real robot as the daemon owns it (hardware.mode: devices): the SICK LMS 200, the
// pan-tilt (FLIR / DP PTU or Amtec PowerCube), the camera through OpenCV, and the
// odometry the API requests carry. One thread owns them all (DESIGN.md Sec. 6): every
// acquisition runs on it to completion before the next, and between acquisitions the
// same thread watches the devices: every `poll` it probes the laser and the pan-tilt
// (a status request, a position query) and lets a failed device reconnect
// (ensure_connected, whose backoff paces the reopening). Every call on a device feeds its
// DeviceHealth (hardware/devices/device_health.hpp), whose transitions are the listener's
// hardware.fault / hardware.recovered. A device that is absent at start is reported
// unavailable and found when it appears; the daemon starts regardless.

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "daemon/service/hardware.hpp"
#include "hardware/devices/clock.hpp"
#include "hardware/devices/device_health.hpp"
#include "hardware/drivers/lms200_driver.hpp"
#include "hardware/drivers/opencv_camera.hpp"
#include "hardware/drivers/powercube_driver.hpp"
#include "hardware/drivers/ptu_driver.hpp"

namespace patrol::daemon {

struct DeviceHardwareParams {
  drivers::Lms200Config laser;  ///< `device` must be set
  /// "ptu" (FLIR / Directed Perception ASCII protocol) or "powercube" (Amtec M5).
  std::string pantilt_driver = "ptu";
  drivers::PtuConfig ptu;              ///< with "ptu"; `device` must be set
  drivers::PowerCubeConfig powercube;  ///< with "powercube"; `device` must be set
  /// No camera: every stop is spatial only (detection says so).
  std::optional<drivers::CameraConfig> camera;
  Calibration calibration;        ///< the camera's size is checked against its intrinsics
  AcquisitionParams acquisition;  ///< images_optional is forced on
  /// How often the idle hardware thread probes healthy devices and retries failed ones.
  std::chrono::milliseconds poll{1000};
  DeviceHealthParams health;
};

class DeviceHardware final : public Hardware {
 public:
  /// Builds the drivers (std::invalid_argument for a configuration a device cannot take)
  /// and starts the hardware thread; nothing is opened before start().
  explicit DeviceHardware(DeviceHardwareParams params);
  ~DeviceHardware() override;
  DeviceHardware(const DeviceHardware&) = delete;
  DeviceHardware& operator=(const DeviceHardware&) = delete;

  /// Opens every device on the hardware thread (a device that does not open is reported
  /// to the listener as a fault and retried by the poll) and starts the poll. Returns
  /// when the first opening is done.
  void start();

  Acquired acquire(const std::optional<RobotPose>& pose,
                   const AcquisitionProgress& progress = {}) override;
  const Calibration& calibration() const override { return params_.calibration; }
  std::string kind() const override { return "devices"; }
  bool tracks_health() const override { return true; }
  void set_health_listener(HardwareListener listener) override;
  nlohmann::json devices() const override;
  std::map<std::string, std::string> unavailable() const override;

  /// One health-tracked device (laser, pan-tilt, camera): exposed for the proxies.
  struct Tracked;

 private:
  template <typename F>
  auto on_hardware_thread(F&& f) -> decltype(f());
  void schedule_poll();
  void poll();  // hardware thread
  void publish(const HardwareHealthEvent& e);
  // A call on a tracked device failed / succeeded (hardware thread).
  void failed(Tracked& t, const DeviceError& error);
  void succeeded(Tracked& t);

  DeviceHardwareParams params_;
  SteadyClock clock_;
  std::unique_ptr<drivers::Lms200Driver> laser_;
  std::unique_ptr<drivers::PtuDriver> ptu_;
  std::unique_ptr<drivers::PowerCubeDriver> powercube_;
  std::unique_ptr<drivers::OpencvCamera> camera_;
  std::unique_ptr<Tracked> laser_health_;
  std::unique_ptr<Tracked> pantilt_health_;
  std::unique_ptr<Tracked> camera_health_;
  class Proxies;
  std::unique_ptr<Proxies> proxies_;
  std::optional<RobotPose> odometry_;  ///< the last pose a request gave (hardware thread)

  mutable std::mutex listener_mutex_;  ///< held while the listener runs
  HardwareListener listener_;

  boost::asio::io_context io_{1};
  std::optional<boost::asio::executor_work_guard<boost::asio::io_context::executor_type>> work_;
  boost::asio::steady_timer timer_{io_};
  std::thread thread_;
};

}  // namespace patrol::daemon
