// Evaluation driver: one stop of a scene recorded twice with the paper's acquisition
// (hardware/acquisition), once on the simulated devices (hardware/sim/devices, simulated
// time) and once on the real drivers (hardware/drivers) talking byte for byte to the
// protocol emulators (hardware/emulators) in real time: the LMS 200 emulator casts its
// beams into the same simulated world from the pose the PTU emulator's position gives,
// so every delay of the wire, the stamps and the pan-tilt interpolation shows in the
// result. The camera of the driver run is OpencvCamera reading the simulated run's seven
// images as an image sequence (the comparison is about the laser and pan-tilt chain).
//
//   drivers_vs_sim SCENE.json [VARIANT] [ROUTE] [POSE] [SEED]
//
// Reported per run: lines per sweep, points, fraction coloured, and the range error of
// every return against the world re-cast without noise at the pan and tilt the
// acquisition assigned to its line (interpolated from the timestamped pan-tilt reads):
// the simulated run shows the sensor noise alone (sigma 1 cm), the driver run adds
// every timing error of the chain.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "core/scan/colourise.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/drivers/lms200_driver.hpp"
#include "hardware/drivers/opencv_camera.hpp"
#include "hardware/drivers/ptu_driver.hpp"
#include "hardware/emulators/lms200_emulator.hpp"
#include "hardware/emulators/ptu_emulator.hpp"
#include "hardware/emulators/world_ranges.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace {

using namespace patrol;
namespace fs = std::filesystem;

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

class FixedOdometry final : public OdometrySource {
 public:
  FixedOdometry(Clock& clock, Transform T) : clock_(clock), T_(std::move(T)) {}
  OdometrySample read() override { return {T_, clock_.now_s()}; }

 private:
  Clock& clock_;
  Transform T_;
};

struct RangeErrors {
  std::vector<double> abs_m;  ///< |measured - expected| per return with an expected range
  std::size_t returns = 0;
  std::size_t unexpected = 0;  ///< a return where the re-cast finds none (or the reverse)
};

/// Every return of `raw` against the world re-cast without noise at its line's
/// interpolated pan and tilt.
RangeErrors range_errors(const RawScan& raw, emulators::WorldLaserView& oracle) {
  RangeErrors e;
  for (const RawSweep& sweep : raw.sweeps) {
    for (const LaserLine& line : sweep.lines) {
      const auto pt = interpolate_pantilt(sweep.pantilt, line.stamp_s);
      if (!pt) continue;
      oracle.set_pantilt(emulators::PanTiltAngles{pt->pan_deg, pt->tilt_deg});
      emulators::LmsScanRequest req;
      req.first_beam_deg = line.first_angle_deg + 90.0;
      req.step_deg = line.step_deg;
      req.count = line.size();
      const std::vector<double> expected = oracle.ranges(req);
      for (std::size_t i = 0; i < line.size(); ++i) {
        const bool measured = line.no_return[i] == NoReturn::kNone;
        const bool exists = !std::isnan(expected[i]);
        if (measured) ++e.returns;
        if (measured && exists) {
          e.abs_m.push_back(std::abs(line.range_mm[i] * 1e-3 - expected[i]));
        } else if (measured != exists) {
          ++e.unexpected;  // near the 8 m limit or at a depth edge
        }
      }
    }
  }
  std::sort(e.abs_m.begin(), e.abs_m.end());
  return e;
}

double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::nan("");
  return sorted[static_cast<std::size_t>(q * static_cast<double>(sorted.size() - 1))];
}

void report(const char* name, const RawScan& raw, const ColouriseStats& s, const RangeErrors& e,
            double wall_s) {
  std::printf("%s:\n", name);
  std::printf("  wall time %.1f s\n", wall_s);
  for (std::size_t k = 0; k < raw.sweeps.size(); ++k) {
    std::printf("  sweep pan %+.0f: %zu lines, %zu pan-tilt reads, %zu points\n",
                raw.sweeps[k].pan_deg, raw.sweeps[k].lines.size(), raw.sweeps[k].pantilt.size(),
                k < s.points_per_sweep.size() ? s.points_per_sweep[k] : 0);
  }
  std::printf(
      "  points %zu (lines without tilt %zu), coloured %zu = %.1f %%\n", s.points,
      s.lines_without_tilt, s.coloured,
      s.points > 0 ? 100.0 * static_cast<double>(s.coloured) / static_cast<double>(s.points) : 0.0);
  std::size_t over5cm = 0;
  for (const double a : e.abs_m) over5cm += a > 0.05 ? 1 : 0;
  std::printf(
      "  range error vs re-cast at the assigned tilt: median %.1f mm, p90 %.1f mm, p99 %.1f mm, "
      "> 5 cm %.2f %% of %zu, return/no-return disagreements %zu\n",
      1e3 * quantile(e.abs_m, 0.5), 1e3 * quantile(e.abs_m, 0.9), 1e3 * quantile(e.abs_m, 0.99),
      e.abs_m.empty() ? 0.0
                      : 100.0 * static_cast<double>(over5cm) / static_cast<double>(e.abs_m.size()),
      e.abs_m.size(), e.unexpected);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SCENE.json [VARIANT] [ROUTE] [POSE] [SEED]\n", argv[0]);
    return 2;
  }
  const std::string variant = argc > 2 ? argv[2] : "reference";
  const std::string route_name = argc > 3 ? argv[3] : "reference";
  const std::size_t pose = argc > 4 ? std::stoul(argv[4]) : 0;
  const std::uint64_t seed = argc > 5 ? std::stoull(argv[5]) : 1;
  const sim::Scene scene = sim::load_scene(argv[1]);
  const auto world = std::make_shared<const sim::World>(sim::build_world(scene, variant));
  const auto& route = scene.routes.at(route_name);
  if (pose >= route.size()) {
    std::fprintf(stderr, "route %s has %zu poses\n", route_name.c_str(), route.size());
    return 2;
  }
  const AcquisitionParams params;

  // 1. The simulated devices.
  sim::SimRigParams rig_params;
  rig_params.seed = seed;
  sim::SimRig rig(*world, rig_params);
  rig.teleport(planar_pose(route[pose].x, route[pose].y, route[pose].yaw));
  const Transform T_world_robot = rig.true_pose();
  auto t0 = std::chrono::steady_clock::now();
  const RawScan sim_raw = acquire_stop(rig.devices(), params);
  const double sim_s = since(t0);
  const ColouriseResult sim_scan = colourise_scan(sim_raw, rig_params.mounting);

  // 2. The drivers on the emulators. The PTU emulator gets the PTU-46 tilt range the
  // simulated unit has (-47..+31 deg), since the sweep ends at +30.
  emulators::PtuEmulatorOptions po;
  po.tilt.min_steps = static_cast<std::int32_t>(-47.0 * 3600.0 / po.tilt.arcsec_per_step);
  po.tilt.max_steps = static_cast<std::int32_t>(31.0 * 3600.0 / po.tilt.arcsec_per_step);
  emulators::PtuEmulator ptu(po);
  const double pan_deg_per_step = po.pan.arcsec_per_step / 3600.0;
  const double tilt_deg_per_step = po.tilt.arcsec_per_step / 3600.0;
  emulators::WorldLaserOptions wo;
  wo.calibration = rig_params.mounting;
  wo.range_sigma_m = rig_params.laser.range_sigma_m;
  wo.seed = seed;
  emulators::WorldLaserView view(world, wo);
  view.set_robot_pose(T_world_robot);
  // The LMS emulator builds a 0.25 deg scan after its 4th revolution and dates it at
  // their middle (LmsScanRequest::time), 20 ms before: the pan-tilt at that time comes
  // from a 1 ms history of the PTU emulator's position, not from its position now.
  std::mutex history_mutex;
  std::deque<std::tuple<emulators::Clock::time_point, double, double>> history;
  std::atomic<bool> sampling{true};
  std::thread sampler([&] {
    while (sampling) {
      const auto now = emulators::Clock::now();
      const double p = ptu.position_steps(ptu::Axis::kPan) * pan_deg_per_step;
      const double t = ptu.position_steps(ptu::Axis::kTilt) * tilt_deg_per_step;
      {
        const std::lock_guard lock(history_mutex);
        history.emplace_back(now, p, t);
        while (history.size() > 2000) history.pop_front();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  view.set_pantilt([&](const emulators::LmsScanRequest& r) {
    const std::lock_guard lock(history_mutex);
    if (history.empty()) return emulators::PanTiltAngles{};
    auto it = std::lower_bound(history.begin(), history.end(), r.time,
                               [](const auto& h, const auto& t) { return std::get<0>(h) < t; });
    if (it == history.end()) --it;
    return emulators::PanTiltAngles{std::get<1>(*it), std::get<2>(*it)};
  });
  emulators::LmsEmulatorOptions lo;
  lo.ranges = view.source();
  lo.seed = seed;
  emulators::Lms200Emulator lms(lo);

  const fs::path dir = fs::temp_directory_path() / ("patrol-dvs-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (std::size_t k = 0; k < sim_raw.images.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%04zu.png", k);
    cv::imwrite((dir / name).string(), sim_raw.images[k].bgr);
  }

  SteadyClock clock;
  drivers::Lms200Config lc;
  lc.device = lms.device_path();
  lc.variant = {100, 25};  // paper Sec. VI-A
  drivers::Lms200Driver laser(lc, clock);
  drivers::PtuConfig pc;
  pc.device = ptu.device_path();
  drivers::PtuDriver pantilt(pc, clock);
  drivers::CameraConfig cc =
      drivers::parse_camera_source("images:" + (dir / "img_%04d.png").string());
  cc.width = rig_params.mounting.camera.width;
  cc.height = rig_params.mounting.camera.height;
  cc.settle_frames = 0;
  drivers::OpencvCamera camera(cc, clock);
  FixedOdometry odometry(clock, sim_raw.T_odom_robot);
  t0 = std::chrono::steady_clock::now();
  laser.open();
  pantilt.open();
  const double open_s = since(t0);
  t0 = std::chrono::steady_clock::now();
  const RawScan drv_raw = acquire_stop({laser, pantilt, camera, odometry, clock}, params);
  const double drv_s = since(t0);
  laser.close();
  sampling = false;
  sampler.join();
  fs::remove_all(dir);
  const ColouriseResult drv_scan = colourise_scan(drv_raw, rig_params.mounting);

  // 3. Both against the world without noise at the tilts they assigned.
  emulators::WorldLaserOptions oo = wo;
  oo.range_sigma_m = 0.0;
  emulators::WorldLaserView oracle(world, oo);
  oracle.set_robot_pose(T_world_robot);
  std::printf("scene %s, variant %s, route %s, pose %zu, seed %llu\n", argv[1], variant.c_str(),
              route_name.c_str(), pose, static_cast<unsigned long long>(seed));
  report("simulated devices", sim_raw, sim_scan.stats, range_errors(sim_raw, oracle), sim_s);
  report("drivers on emulators", drv_raw, drv_scan.stats, range_errors(drv_raw, oracle), drv_s);
  const drivers::Lms200Metrics lm = laser.metrics();
  const drivers::PtuMetrics pm = pantilt.metrics();
  std::printf(
      "  driver start-up %.1f s; LMS: %llu scans, %llu rejected, %llu lines dropped, "
      "%llu bad CRCs; emulator skipped %llu revolutions; PTU: %llu commands, %llu implausible "
      "reads, %llu resyncs\n",
      open_s, static_cast<unsigned long long>(lm.scans),
      static_cast<unsigned long long>(lm.scans_rejected),
      static_cast<unsigned long long>(lm.lines_dropped),
      static_cast<unsigned long long>(lm.decoder.bad_crc),
      static_cast<unsigned long long>(lms.lms_counters().scans_skipped),
      static_cast<unsigned long long>(pm.commands),
      static_cast<unsigned long long>(pm.implausible_positions),
      static_cast<unsigned long long>(pm.resyncs));
  return 0;
}
