#include "daemon/service/device_hardware.hpp"

#include <boost/asio/post.hpp>
#include <future>
#include <type_traits>

#include "api/log.hpp"
#include "core/cloud/transform.hpp"

namespace patrol::daemon {
namespace {

using SteadyTime = std::chrono::steady_clock;

std::shared_ptr<spdlog::logger> log() { return api::component_logger("hardware"); }

}  // namespace

/// The health of one device as the hardware thread sees it, and the copy API threads
/// read (under DeviceHardware's state of this struct's mutex).
struct DeviceHardware::Tracked {
  Tracked(std::string role_, std::string model_, std::string port_, DeviceHealthParams params)
      : role(std::move(role_)),
        model(std::move(model_)),
        port(std::move(port_)),
        health(role, params) {}

  std::string role;
  std::string model;
  std::string port;
  DeviceHealth health;     ///< hardware thread only
  double last_ok_s = 0.0;  ///< hardware thread only: the last call that succeeded

  mutable std::mutex mutex;  ///< guards the copies below
  bool available = true;
  std::string error;
  std::uint64_t faults = 0;
  std::uint64_t recoveries = 0;
};

/// The devices behind the acquisition's interfaces, each call feeding its device's
/// health, so a failure in the middle of a stop is a hardware.fault as much as one an
/// idle probe finds. The odometry is the pose of the request (or the last one given).
class DeviceHardware::Proxies {
 public:
  Proxies(DeviceHardware& hw, LaserScanner& laser, PanTilt& pantilt, Camera* camera)
      : laser_(hw, laser), pantilt_(hw, pantilt), camera_(hw, camera), odometry_(hw) {}

  AcquisitionDevices devices(Clock& clock) { return {laser_, pantilt_, camera_, odometry_, clock}; }

 private:
  template <typename F>
  static auto tracked(DeviceHardware& hw, Tracked& t, F&& f) -> decltype(f()) {
    try {
      if constexpr (std::is_void_v<decltype(f())>) {
        f();
        hw.succeeded(t);
      } else {
        auto r = f();
        hw.succeeded(t);
        return r;
      }
    } catch (const DeviceError& e) {
      hw.failed(t, e);
      throw;
    }
  }

  class Laser final : public LaserScanner {
   public:
    Laser(DeviceHardware& hw, LaserScanner& d) : hw_(hw), d_(d) {}
    LaserScannerInfo info() const override { return d_.info(); }
    void start() override {
      tracked(hw_, *hw_.laser_health_, [&] { d_.start(); });
    }
    void stop() override {
      tracked(hw_, *hw_.laser_health_, [&] { d_.stop(); });
    }
    LaserLine read_line(double timeout_s) override {
      return tracked(hw_, *hw_.laser_health_, [&] { return d_.read_line(timeout_s); });
    }

   private:
    DeviceHardware& hw_;
    LaserScanner& d_;
  };

  class Unit final : public PanTilt {
   public:
    Unit(DeviceHardware& hw, PanTilt& d) : hw_(hw), d_(d) {}
    PanTiltLimits limits() const override { return d_.limits(); }
    void set_speed(double p, double t) override {
      tracked(hw_, *hw_.pantilt_health_, [&] { d_.set_speed(p, t); });
    }
    void move_to(double p, double t) override {
      tracked(hw_, *hw_.pantilt_health_, [&] { d_.move_to(p, t); });
    }
    void wait(double timeout_s) override {
      tracked(hw_, *hw_.pantilt_health_, [&] { d_.wait(timeout_s); });
    }
    PanTiltSample position() override {
      return tracked(hw_, *hw_.pantilt_health_, [&] { return d_.position(); });
    }
    bool moving() override {
      return tracked(hw_, *hw_.pantilt_health_, [&] { return d_.moving(); });
    }
    void halt() override {
      tracked(hw_, *hw_.pantilt_health_, [&] { d_.halt(); });
    }

   private:
    DeviceHardware& hw_;
    PanTilt& d_;
  };

  class Cam final : public Camera {
   public:
    Cam(DeviceHardware& hw, Camera* d) : hw_(hw), d_(d) {}
    int width() const override { return d_ != nullptr ? d_->width() : 0; }
    int height() const override { return d_ != nullptr ? d_->height() : 0; }
    CameraFrame grab(double timeout_s) override {
      if (d_ == nullptr) {
        // Not a fault: the configuration has no camera (reported once, in /status).
        throw DeviceError(DeviceErrorKind::kFault, "camera", "no camera configured");
      }
      return tracked(hw_, *hw_.camera_health_, [&] { return d_->grab(timeout_s); });
    }

   private:
    DeviceHardware& hw_;
    Camera* d_;
  };

  class Odometry final : public OdometrySource {
   public:
    explicit Odometry(DeviceHardware& hw) : hw_(hw) {}
    OdometrySample read() override {
      const RobotPose p = hw_.odometry_.value_or(RobotPose{});
      return {planar_pose(p.x_m, p.y_m, p.yaw_rad), hw_.clock_.now_s()};
    }

   private:
    DeviceHardware& hw_;
  };

  Laser laser_;
  Unit pantilt_;
  Cam camera_;
  Odometry odometry_;
};

DeviceHardware::DeviceHardware(DeviceHardwareParams params) : params_(std::move(params)) {
  params_.acquisition.images_optional = true;
  laser_ = std::make_unique<drivers::Lms200Driver>(params_.laser, clock_);
  laser_health_ =
      std::make_unique<Tracked>("laser", "SICK LMS 200", params_.laser.device, params_.health);
  PanTilt* unit = nullptr;
  if (params_.pantilt_driver == "ptu") {
    ptu_ = std::make_unique<drivers::PtuDriver>(params_.ptu, clock_);
    unit = ptu_.get();
    pantilt_health_ =
        std::make_unique<Tracked>("pan-tilt", "FLIR / DP PTU", params_.ptu.device, params_.health);
  } else if (params_.pantilt_driver == "powercube") {
    powercube_ = std::make_unique<drivers::PowerCubeDriver>(params_.powercube, clock_);
    unit = powercube_.get();
    pantilt_health_ = std::make_unique<Tracked>("pan-tilt", "Amtec PowerCube",
                                                params_.powercube.device, params_.health);
  } else {
    throw std::invalid_argument("hardware.pantilt.driver: '" + params_.pantilt_driver +
                                "' is not ptu or powercube");
  }
  if (params_.camera) {
    drivers::CameraConfig cc = *params_.camera;
    cc.width = params_.calibration.camera.width;
    cc.height = params_.calibration.camera.height;
    camera_ = std::make_unique<drivers::OpencvCamera>(cc, clock_);
    camera_health_ =
        std::make_unique<Tracked>("camera", "OpenCV camera", cc.source, params_.health);
  } else {
    camera_health_ = std::make_unique<Tracked>("camera", "none", "", params_.health);
    const std::lock_guard lock(camera_health_->mutex);
    camera_health_->available = false;
    camera_health_->error = "no camera configured (hardware.camera.source): scans are spatial only";
  }
  proxies_ = std::make_unique<Proxies>(*this, *laser_, *unit, camera_.get());
  work_.emplace(boost::asio::make_work_guard(io_));
  thread_ = std::thread([this] { io_.run(); });
}

DeviceHardware::~DeviceHardware() {
  boost::asio::post(io_, [this] { timer_.cancel(); });
  work_.reset();
  io_.stop();
  if (thread_.joinable()) thread_.join();
  // The drivers' own threads stop in their destructors (laser reader, camera worker).
}

template <typename F>
auto DeviceHardware::on_hardware_thread(F&& f) -> decltype(f()) {
  using R = decltype(f());
  std::packaged_task<R()> task(std::forward<F>(f));
  auto future = task.get_future();
  boost::asio::post(io_, [&task] { task(); });
  return future.get();
}

void DeviceHardware::set_health_listener(HardwareListener listener) {
  const std::lock_guard lock(listener_mutex_);
  listener_ = std::move(listener);
}

void DeviceHardware::publish(const HardwareHealthEvent& e) {
  if (e.fault) {
    log()->error("{} ({} on {}) unavailable: {}", e.device, e.model, e.port, e.message);
  } else {
    log()->info("{} ({} on {}) works again after {:.1f} s", e.device, e.model, e.port,
                e.down_for_s);
  }
  const std::lock_guard lock(listener_mutex_);
  if (listener_) listener_(e);
}

void DeviceHardware::failed(Tracked& t, const DeviceError& error) {
  const double now = clock_.now_s();
  const auto e = t.health.failed(error, now);
  if (!e) return;
  {
    const std::lock_guard lock(t.mutex);
    t.available = false;
    t.error = error.what();
    ++t.faults;
  }
  HardwareHealthEvent out;
  out.fault = true;
  out.device = t.role;
  out.model = t.model;
  out.port = t.port;
  out.kind = std::string(to_string(error.kind()));
  out.message = error.what();
  out.detected_after_s = now - t.last_ok_s;
  publish(out);
}

void DeviceHardware::succeeded(Tracked& t) {
  const double now = clock_.now_s();
  t.last_ok_s = now;
  const auto e = t.health.succeeded(now);
  if (!e) return;
  {
    const std::lock_guard lock(t.mutex);
    t.available = true;
    t.error.clear();
    ++t.recoveries;
  }
  HardwareHealthEvent out;
  out.fault = false;
  out.device = t.role;
  out.model = t.model;
  out.port = t.port;
  out.message = e->message;
  out.down_for_s = e->down_for_s;
  publish(out);
}

void DeviceHardware::start() {
  on_hardware_thread([this] {
    const auto open = [this](Tracked& t, const std::function<void()>& f) {
      try {
        f();
        succeeded(t);
        log()->info("{} ({}) open on {}", t.role, t.model, t.port);
      } catch (const DeviceError& e) {
        // Absent or silent at start: unavailable now, found by the poll when it comes.
        if (e.kind() == DeviceErrorKind::kDisconnected) {
          failed(t, e);
        } else {
          failed(t, DeviceError(DeviceErrorKind::kDisconnected, e.device(),
                                std::string("no answer at start (") + e.what() + ")"));
        }
      }
    };
    open(*laser_health_, [this] { laser_->open(); });
    if (ptu_) open(*pantilt_health_, [this] { ptu_->open(); });
    if (powercube_) open(*pantilt_health_, [this] { powercube_->open(); });
    if (camera_) open(*camera_health_, [this] { camera_->open(5.0); });
    schedule_poll();
  });
}

void DeviceHardware::schedule_poll() {
  timer_.expires_after(params_.poll);
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec) return;
    poll();
    schedule_poll();
  });
}

void DeviceHardware::poll() {
  // Between acquisitions (this runs on the hardware thread): a connected device is
  // probed with one cheap exchange, so an unplugged one is noticed while the robot
  // stands; a lost one is reopened when its driver's backoff allows.
  // A device that is down while its port stays open (it went silent, or rebooted into
  // its power-on rate) is opened afresh, which finds its rate and configures it again.
  const auto watch = [this](Tracked& t, const std::function<bool()>& connected,
                            const std::function<bool()>& reconnect,
                            const std::function<void()>& probe,
                            const std::function<void()>& reopen) {
    if (!connected()) {
      if (reconnect()) {
        succeeded(t);
      } else {
        failed(t, DeviceError(DeviceErrorKind::kDisconnected, t.model, "not connected"));
      }
      return;
    }
    try {
      if (t.health.healthy()) {
        probe();
      } else {
        reopen();
      }
      succeeded(t);
    } catch (const DeviceError& e) {
      failed(t, e);
    }
  };
  watch(
      *laser_health_, [this] { return laser_->connected(); },
      [this] { return laser_->ensure_connected(); }, [this] { laser_->request_status(); },
      [this] {
        laser_->close();
        laser_->open();
      });
  if (ptu_) {
    watch(
        *pantilt_health_, [this] { return ptu_->ensure_connected(); },
        [this] { return ptu_->ensure_connected(); }, [this] { ptu_->position(); },
        [this] {
          ptu_->close();
          ptu_->open();
        });
  }
  if (powercube_) {
    watch(
        *pantilt_health_, [this] { return powercube_->connected(); },
        [this] { return powercube_->ensure_connected(); }, [this] { powercube_->position(); },
        [this] {
          powercube_->close();
          powercube_->open();
        });
  }
  // The camera is not probed (a grab costs a frame, and an image sequence would lose
  // one); a failed camera is retried by the next stop's first image.
}

Acquired DeviceHardware::acquire(const std::optional<RobotPose>& pose,
                                 const AcquisitionProgress& progress) {
  const auto asked = SteadyTime::now();
  return on_hardware_thread([&]() -> Acquired {
    Acquired out;
    out.queued_s = std::chrono::duration<double>(SteadyTime::now() - asked).count();
    out.started = SteadyTime::now();
    if (pose) odometry_ = pose;  // without one the robot has not moved since the last
    AcquisitionParams ap = params_.acquisition;
    if (!camera_) ap.image_pans_deg.clear();  // nothing to grab: spatial only
    AcquisitionReport report;
    out.raw = acquire_stop(proxies_->devices(clock_), ap, progress, &report);
    out.camera_failure = report.camera_failure;
    if (!camera_) {
      out.camera_failure = DeviceError(DeviceErrorKind::kFault, "camera", "no camera configured");
    }
    out.ended = SteadyTime::now();
    out.wall_s = std::chrono::duration<double>(out.ended - out.started).count();
    return out;
  });
}

nlohmann::json DeviceHardware::devices() const {
  nlohmann::json list = nlohmann::json::array();
  for (const Tracked* t : {laser_health_.get(), pantilt_health_.get(), camera_health_.get()}) {
    const std::lock_guard lock(t->mutex);
    list.push_back({{"name", t->role},
                    {"model", t->model},
                    {"port", t->port},
                    {"available", t->available},
                    {"error", t->available ? nlohmann::json(nullptr) : nlohmann::json(t->error)},
                    {"faults", t->faults},
                    {"recoveries", t->recoveries}});
  }
  return list;
}

std::map<std::string, std::string> DeviceHardware::unavailable() const {
  std::map<std::string, std::string> out;
  for (const Tracked* t : {laser_health_.get(), pantilt_health_.get(), camera_health_.get()}) {
    const std::lock_guard lock(t->mutex);
    if (!t->available) out[t->role] = t->error;
  }
  return out;
}

}  // namespace patrol::daemon
