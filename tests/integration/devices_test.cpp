// patrold "on hardware" (hardware.mode: devices): the real drivers on the protocol
// emulators' pseudo-terminals, the simulated lab behind the wire (the LMS 200 emulator
// casts its beams into the world from the PTU emulator's position), the camera an
// OpenCV image sequence. A reference scan is acquired through the API; then the laser
// is unplugged (its pty closes) while the daemon runs: a hardware.fault event must come,
// /status must list the laser unavailable, an acquisition must be refused with a 503
// naming the laser; plugged back in (a fresh pty behind the same path, the device in its
// power-on state at 9600 Bd), a hardware.recovered event must come and an acquisition
// must succeed again. The times from unplugging to the fault event and from plugging
// in to the recovery are printed (docs/daemon.md quotes them).
#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/imgcodecs.hpp>

#include "daemon_process.hpp"
#include "hardware/emulators/lms200_emulator.hpp"
#include "hardware/emulators/ptu_emulator.hpp"
#include "hardware/emulators/world_ranges.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::testing {
namespace {

using http::verb;
using Clock = std::chrono::steady_clock;

const std::string kScene = std::string(PATROL_SOURCE_DIR) + "/hardware/sim/scenes/paper_lab.json";

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The first event of `type` (about `device`) that arrived after `after`; its arrival.
std::optional<Clock::time_point> arrival(EventReader& reader, const std::string& type,
                                         const std::string& device, Clock::time_point after) {
  const auto events = reader.events();
  const auto times = reader.times();
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (times[i] < after || events[i]["type"] != type) continue;
    if (events[i]["data"].value("device", "") == device) return times[i];
  }
  return std::nullopt;
}

std::optional<Clock::time_point> wait_event(EventReader& reader, const std::string& type,
                                            const std::string& device, Clock::time_point after,
                                            double limit_s) {
  const auto t0 = Clock::now();
  while (seconds_since(t0) < limit_s) {
    if (const auto t = arrival(reader, type, device, after)) return t;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

bool laser_available(const DaemonProcess& d, const std::string& token) {
  const auto status = d.call(verb::get, "/api/v1/status", token).json();
  for (const auto& dev : status["hardware"]["devices"]) {
    if (dev["name"] == "laser") return dev["available"].get<bool>();
  }
  ADD_FAILURE() << "no laser in " << status.dump();
  return false;
}

/// The emulated rig: a PTU with the PTU-46's tilt range (the simulated unit's), an LMS
/// 200 whose beams follow the PTU's position into the lab.
struct EmulatedRig {
  emulators::PtuEmulator ptu{[] {
    emulators::PtuEmulatorOptions o;
    o.tilt.min_steps = static_cast<std::int32_t>(-47.0 * 3600.0 / o.tilt.arcsec_per_step);
    o.tilt.max_steps = static_cast<std::int32_t>(31.0 * 3600.0 / o.tilt.arcsec_per_step);
    return o;
  }()};
  std::shared_ptr<const sim::World> world =
      std::make_shared<const sim::World>(sim::build_world(sim::load_scene(kScene), "reference"));
  emulators::WorldLaserView view;
  std::unique_ptr<emulators::Lms200Emulator> lms;

  explicit EmulatedRig(const Calibration& calibration)
      : view(world, [&] {
          emulators::WorldLaserOptions o;
          o.calibration = calibration;
          return o;
        }()) {
    view.set_robot_pose(planar_pose(1.7, 2.0, 0.0));  // a stop of the reference route
    const emulators::PtuAxisOptions pan = emulators::PtuEmulatorOptions{}.pan;
    const double pan_deg = pan.arcsec_per_step / 3600.0;
    const double tilt_deg = emulators::PtuEmulatorOptions{}.tilt.arcsec_per_step / 3600.0;
    view.set_pantilt([this, pan_deg, tilt_deg](const emulators::LmsScanRequest&) {
      return emulators::PanTiltAngles{ptu.position_steps(ptu::Axis::kPan) * pan_deg,
                                      ptu.position_steps(ptu::Axis::kTilt) * tilt_deg};
    });
    emulators::LmsEmulatorOptions lo;
    lo.ranges = view.source();
    lms = std::make_unique<emulators::Lms200Emulator>(lo);
  }
};

TEST(DevicesIntegration, LaserRemovedAndReturnedWhilePatroldRuns) {
  TempDir state;
  // A small camera keeps the image sequence and the colourising cheap; the calibration
  // file is the dataset format's calibration object.
  const int w = 320, h = 240;
  const double f = 0.5 * w / std::tan(0.5 * 70.0 * 3.14159265358979323846 / 180.0);
  const nlohmann::json identity = {{"translation_m", {0, 0, 0}}, {"rotation_xyzw", {0, 0, 0, 1}}};
  const Transform cam = Calibration::default_T_pantilt_camera(0.2);
  const Eigen::Quaterniond q(cam.linear());
  const nlohmann::json calibration = {
      {"T_robot_pantilt", {{"translation_m", {0, 0, 1}}, {"rotation_xyzw", {0, 0, 0, 1}}}},
      {"T_pantilt_laser", identity},
      {"T_pantilt_camera",
       {{"translation_m", {cam.translation().x(), cam.translation().y(), cam.translation().z()}},
        {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}}}},
      {"camera",
       {{"width", w}, {"height", h}, {"fx", f}, {"fy", f}, {"cx", w / 2.0}, {"cy", h / 2.0}}}};
  std::ofstream(state / "calibration.json") << calibration.dump(1);
  for (int k = 0; k < 40; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%04d.png", k);
    cv::imwrite((state / name).string(), cv::Mat(h, w, CV_8UC3, cv::Scalar(40 + k, 90, 160)));
  }
  Calibration calib;
  calib.camera = PinholeCamera{f, f, w / 2.0, h / 2.0, w, h};
  EmulatedRig rig(calib);

  // One short sweep and one image per stop: the devices run in real time.
  DaemonProcess daemon(
      state,
      "hardware:\n"
      "  mode: devices\n"
      "  laser: {device: " +
          rig.lms->device_path() +
          ", baud: 500000, fov_deg: 100, resolution_deg: 1}\n"
          "  pantilt: {driver: ptu, device: " +
          rig.ptu.device_path() +
          "}\n"
          "  camera: {source: \"images:" +
          (state / "img_%04d.png").string() +
          "\", settle_frames: 0}\n"
          "  calibration: " +
          (state / "calibration.json").string() +
          "\n"
          "  poll_ms: 200\n"
          "  acquisition: {sweep_pans_deg: [0], tilt_from_deg: -10, tilt_to_deg: 10,\n"
          "    sweep_tilt_speed_deg_s: 20, image_pans_deg: [0], image_tilt_deg: -5}\n");
  const std::string token = run_tool({PATROLCTL_BINARY, "token", "create", "--role", "operator",
                                      "--name", "robot", "--state-dir", state.path().string()});
  daemon.start();
  const auto ticket = daemon.call(verb::post, "/api/v1/events/tickets", token).json()["ticket"];
  EventReader reader(daemon.port(), ticket.get<std::string>());
  ASSERT_TRUE(laser_available(daemon, token)) << daemon.log();

  const auto model = daemon.call(verb::post, "/api/v1/models", token, R"({"name": "hw"})");
  ASSERT_EQ(model.status, 201) << model.body;
  const std::string scans =
      "/api/v1/models/" + std::to_string(model.json()["id"].get<std::int64_t>()) + "/scans";
  const std::string at_stop = R"({"pose": {"x_m": 1.7, "y_m": 2.0, "yaw_rad": 0}})";

  // 1. A reference scan on the emulated hardware.
  auto t0 = Clock::now();
  const auto first = daemon.call(verb::post, scans, token, at_stop);
  ASSERT_EQ(first.status, 202) << first.body;
  const auto ok = wait_job(daemon, first.json()["job_id"], 60, token);
  ASSERT_EQ(ok["state"], "succeeded") << ok.dump() << daemon.log();
  const double acquire_s = seconds_since(t0);

  // 2. The laser unplugged: the idle probe notices, /status and the 503 say so.
  const auto unplugged = Clock::now();
  rig.lms->disappear();
  const auto fault = wait_event(reader, "hardware.fault", "laser", unplugged, 20);
  ASSERT_TRUE(fault) << daemon.log();
  const double fault_after_s = std::chrono::duration<double>(*fault - unplugged).count();
  EXPECT_FALSE(laser_available(daemon, token));
  const auto refused = daemon.call(verb::post, scans, token, at_stop);
  EXPECT_EQ(refused.status, 503) << refused.body;
  EXPECT_EQ(refused.headers.at("content-type"), "application/problem+json");
  EXPECT_NE(refused.json().value("detail", "").find("laser"), std::string::npos) << refused.body;
  EXPECT_NE(refused.json().value("detail", "").find(rig.lms->device_path()), std::string::npos)
      << refused.body;
  EXPECT_TRUE(refused.headers.count("retry-after")) << refused.body;

  // 3. Plugged back in: found by the reconnection, announced, acquisitions work again.
  const auto plugged = Clock::now();
  rig.lms->reappear();
  const auto recovered = wait_event(reader, "hardware.recovered", "laser", plugged, 30);
  ASSERT_TRUE(recovered) << daemon.log();
  const double recovered_after_s = std::chrono::duration<double>(*recovered - plugged).count();
  EXPECT_TRUE(laser_available(daemon, token));
  const auto again = daemon.call(verb::post, scans, token, at_stop);
  ASSERT_EQ(again.status, 202) << again.body;
  const auto ok2 = wait_job(daemon, again.json()["job_id"], 60, token);
  EXPECT_EQ(ok2["state"], "succeeded") << ok2.dump() << daemon.log();

  // Exactly one fault and one recovery of the laser; the metrics agree.
  int faults = 0, recoveries = 0;
  for (const auto& e : reader.events()) {
    if (e["data"].value("device", "") != "laser") continue;
    faults += e["type"] == "hardware.fault" ? 1 : 0;
    recoveries += e["type"] == "hardware.recovered" ? 1 : 0;
  }
  EXPECT_EQ(faults, 1);
  EXPECT_EQ(recoveries, 1);
  const auto metrics = daemon.call(verb::get, "/metrics", token).body;
  EXPECT_NE(metrics.find("patrol_hardware_faults_total{device=\"laser\"} 1"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("patrol_hardware_device_up{device=\"laser\"} 1"), std::string::npos)
      << metrics;
  // The poll runs every 0.2 s and the driver reopens with a backoff from 0.2 to 5 s, so
  // both transitions are bounded by a few seconds.
  EXPECT_LT(fault_after_s, 5.0);
  EXPECT_LT(recovered_after_s, 10.0);
  std::printf(
      "[ devices  ] reference scan %.1f s; laser unplugged -> hardware.fault after %.2f s; "
      "plugged in -> hardware.recovered after %.2f s\n",
      acquire_s, fault_after_s, recovered_after_s);
  EXPECT_EQ(daemon.terminate(), 0);
}

}  // namespace
}  // namespace patrol::testing
