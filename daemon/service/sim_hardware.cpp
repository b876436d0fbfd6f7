#include "daemon/service/sim_hardware.hpp"

#include <boost/asio/executor_work_guard.hpp>
#include <chrono>

#include "core/cloud/transform.hpp"

namespace patrol::daemon {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string names_of(const sim::Scene& scene) {
  std::string known;
  for (const auto& v : scene.variants) known += (known.empty() ? "" : ", ") + v.name;
  return known;
}

}  // namespace

SimHardware::SimHardware(SimHardwareParams params)
    : config_(std::move(params)), scene_(sim::load_scene(config_.scene)) {
  if (!scene_.find_variant(config_.variant)) {
    throw SimRequestError("hardware.sim.variant: scene " + config_.scene.string() +
                          " has no variant '" + config_.variant + "' (it has: " + names_of(scene_) +
                          ")");
  }
  params_.seed = config_.seed;
  work_.emplace(boost::asio::make_work_guard(io_));
  thread_ = std::thread([this] { io_.run(); });
  try {
    on_hardware_thread([this] { make_rig(config_.variant); });
  } catch (...) {
    work_.reset();
    io_.stop();
    thread_.join();
    throw;
  }
}

SimHardware::~SimHardware() {
  work_.reset();
  io_.stop();
  if (thread_.joinable()) thread_.join();
}

const sim::World& SimHardware::world_of(const std::string& variant) {
  auto& slot = worlds_[variant];
  if (!slot) slot = std::make_unique<sim::World>(sim::build_world(scene_, variant));
  return *slot;
}

void SimHardware::make_rig(const std::string& variant) {
  const sim::World& world = world_of(variant);
  sim::SimRigParams p = params_;
  // Every rig draws its own noise: the patrol after a switch is not the tour's twin.
  p.seed = sim::mix_seed(params_.seed, rigs_made_++);
  rig_ = std::make_unique<sim::SimRig>(world, p);
  std::lock_guard lock(state_mutex_);
  rig_->faults() = faults_;
  variant_ = variant;
  if (pose_) rig_->teleport(planar_pose(pose_->x_m, pose_->y_m, pose_->yaw_rad));
}

Acquired SimHardware::acquire(const std::optional<RobotPose>& pose,
                              const AcquisitionProgress& progress) {
  const auto asked = Clock::now();
  return on_hardware_thread([&]() -> Acquired {
    Acquired out;
    out.queued_s = seconds_since(asked);
    const auto t0 = Clock::now();
    out.started = t0;
    if (pose) {
      rig_->teleport(planar_pose(pose->x_m, pose->y_m, pose->yaw_rad));
      std::lock_guard lock(state_mutex_);
      pose_ = pose;
    } else if (stops_ == 0 && !pose_) {
      rig_->teleport(Transform::Identity());
      std::lock_guard lock(state_mutex_);
      pose_ = RobotPose{};
    }
    const double sim_t0 = rig_->clock().now_s();
    AcquisitionReport report;
    out.raw = acquire_stop(rig_->devices(), config_.acquisition, progress, &report);
    out.camera_failure = report.camera_failure;
    out.raw.T_world_robot_true = rig_->true_pose();
    out.simulated_s = rig_->clock().now_s() - sim_t0;
    out.ended = Clock::now();
    out.wall_s = std::chrono::duration<double>(out.ended - t0).count();
    ++stops_;
    std::lock_guard lock(state_mutex_);
    out.variant = variant_;
    return out;
  });
}

void SimHardware::set_variant(const std::string& variant) {
  if (!scene_.find_variant(variant)) {
    throw SimRequestError("scene " + scene_.name + " has no variant '" + variant +
                          "' (it has: " + names_of(scene_) + ")");
  }
  on_hardware_thread([&] { make_rig(variant); });
}

std::string SimHardware::variant() const {
  std::lock_guard lock(state_mutex_);
  return variant_;
}

void SimHardware::set_fault(const std::string& device, std::optional<DeviceErrorKind> kind) {
  if (device != "laser" && device != "camera") {
    throw SimRequestError("no simulated device '" + device + "' can fail (laser, camera)");
  }
  on_hardware_thread([&] {
    std::lock_guard lock(state_mutex_);
    (device == "laser" ? faults_.laser : faults_.camera) = kind;
    rig_->faults() = faults_;
  });
}

std::vector<RobotPose> SimHardware::route(const std::string& name) const {
  const auto it = scene_.routes.find(name);
  if (it == scene_.routes.end()) {
    std::string known;
    for (const auto& [n, r] : scene_.routes) known += (known.empty() ? "" : ", ") + n;
    throw SimRequestError("scene " + scene_.name + " has no route '" + name +
                          "' (it has: " + known + ")");
  }
  std::vector<RobotPose> poses;
  for (const sim::RoutePose& p : it->second) poses.push_back({p.x, p.y, p.yaw});
  return poses;
}

nlohmann::json SimHardware::describe() const {
  nlohmann::json variants = nlohmann::json::array();
  for (const auto& v : scene_.variants) {
    variants.push_back({{"name", v.name}, {"description", v.description}});
  }
  nlohmann::json routes = nlohmann::json::object();
  for (const auto& [n, r] : scene_.routes) routes[n] = r.size();
  std::lock_guard lock(state_mutex_);
  auto fault = [](const std::optional<DeviceErrorKind>& k) {
    return k ? nlohmann::json(std::string(to_string(*k))) : nlohmann::json(nullptr);
  };
  return {
      {"scene", scene_.name},
      {"scene_file", config_.scene.string()},
      {"variant", variant_},
      {"variants", variants},
      {"routes", routes},
      {"pose",
       pose_ ? nlohmann::json{{"x_m", pose_->x_m}, {"y_m", pose_->y_m}, {"yaw_rad", pose_->yaw_rad}}
             : nlohmann::json(nullptr)},
      {"faults", {{"laser", fault(faults_.laser)}, {"camera", fault(faults_.camera)}}}};
}

}  // namespace patrol::daemon
