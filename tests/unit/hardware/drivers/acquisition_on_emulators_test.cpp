// One stop of the paper's acquisition (hardware/acquisition) on the real drivers, with
// the emulators behind the wire: the LMS 200 emulator casts its beams into a simulated
// floor from the pose the PTU emulator's position gives, so the tilt each line was
// measured at can be read back from its range and compared with the tilt the
// acquisition interpolates from the timestamped pan-tilt positions. That checks the
// whole timing chain: scan stamps on arrival, position reads stamped mid-query.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>

#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/drivers/lms200_driver.hpp"
#include "hardware/drivers/opencv_camera.hpp"
#include "hardware/drivers/ptu_driver.hpp"
#include "hardware/emulators/ptu_emulator.hpp"
#include "hardware/emulators/world_ranges.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol {
namespace {

namespace fs = std::filesystem;

class StillOdometry final : public OdometrySource {
 public:
  explicit StillOdometry(Clock& clock) : clock_(clock) {}
  OdometrySample read() override { return {Transform::Identity(), clock_.now_s()}; }

 private:
  Clock& clock_;
};

std::shared_ptr<const sim::World> floor_world() {
  const auto doc = nlohmann::json::parse(R"({
    "format": "patrol-scene", "version": 1, "name": "floor",
    "materials": {"grey": {"type": "solid", "colour": [128, 128, 128]}},
    "objects": [{"name": "floor", "material": "grey",
      "primitives": [{"type": "quad", "centre": [0, 0, 0], "size": [40, 40], "normal": [0, 0, 1]}]}],
    "lighting": {"ambient": 1.0, "lights": []},
    "routes": {"reference": [[0, 0, 0]], "patrol": [[0, 0, 0]]}
  })");
  return std::make_shared<const sim::World>(
      sim::build_world(sim::parse_scene(doc, "floor"), "reference"));
}

TEST(AcquisitionOnEmulators, LineTiltsFromTheTimestampsMatchWhatTheLaserSaw) {
  // The pan-tilt unit and the laser on it.
  emulators::PtuEmulator ptu;
  const double pan_deg_per_step = emulators::PtuAxisOptions{}.arcsec_per_step / 3600.0;
  const double tilt_deg_per_step = emulators::PtuEmulatorOptions{}.tilt.arcsec_per_step / 3600.0;
  emulators::WorldLaserOptions wo;
  wo.range_sigma_m = 0.0;
  emulators::WorldLaserView view(floor_world(), wo);
  view.set_pantilt([&](const emulators::LmsScanRequest&) {
    return emulators::PanTiltAngles{ptu.position_steps(ptu::Axis::kPan) * pan_deg_per_step,
                                    ptu.position_steps(ptu::Axis::kTilt) * tilt_deg_per_step};
  });
  emulators::LmsEmulatorOptions lo;
  lo.ranges = view.source();
  emulators::Lms200Emulator lms(lo);

  // A camera: an image sequence of the calibrated size.
  const fs::path dir = fs::temp_directory_path() / ("patrol-acq-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (int k = 0; k < 8; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%04d.png", k);
    cv::imwrite((dir / name).string(), cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(k)));
  }

  SteadyClock clock;
  drivers::Lms200Config lc;
  lc.device = lms.device_path();
  lc.variant = {100, 100};  // one revolution per line: measured when sent
  drivers::Lms200Driver laser(lc, clock);
  drivers::PtuConfig pc;
  pc.device = ptu.device_path();
  drivers::PtuDriver pantilt(pc, clock);
  drivers::CameraConfig cc =
      drivers::parse_camera_source("images:" + (dir / "img_%04d.png").string());
  cc.width = 64;
  cc.height = 48;
  cc.settle_frames = 0;
  drivers::OpencvCamera camera(cc, clock);
  StillOdometry odometry(clock);
  laser.open();
  pantilt.open();

  AcquisitionParams params;
  params.sweep_pans_deg = {0.0};
  params.tilt_from_deg = 10.0;  // the centre beam meets the floor 5.8 m away ...
  params.tilt_to_deg = 25.0;    // ... and 2.4 m away
  params.sweep_tilt_speed_deg_s = 20.0;
  // A position read takes ~20 ms at 9600 Bd; after every line (75 lines/s here) the
  // reads would fall behind the lines, and the lines still queued when the tilt arrives
  // are dropped with the stop. Every 50 ms keeps up and still brackets every line.
  params.pantilt_poll_period_s = 0.05;
  params.image_pans_deg = {0.0};
  params.settle_s = 0.0;
  const RawScan raw = acquire_stop({laser, pantilt, camera, odometry, clock}, params);
  fs::remove_all(dir);

  ASSERT_EQ(raw.sweeps.size(), 1U);
  ASSERT_EQ(raw.images.size(), 1U);
  const RawSweep& sweep = raw.sweeps[0];
  // 15 deg at 20 deg/s = 0.75 s of 75 lines/s = 56; 20 allows for a loaded machine.
  ASSERT_GE(sweep.lines.size(), 20U);
  std::vector<double> errors;
  for (const LaserLine& line : sweep.lines) {
    const std::size_t centre = line.size() / 2;  // straight ahead
    if (line.no_return[centre] != NoReturn::kNone) continue;
    const auto pt = interpolate_pantilt(sweep.pantilt, line.stamp_s);
    if (!pt) continue;
    // The laser is 1 m above the floor: the centre beam at tilt t travels 1 / sin t.
    const double seen_deg = std::asin(1000.0 / line.range_mm[centre]) * 180.0 / std::numbers::pi;
    errors.push_back(std::abs(seen_deg - pt->tilt_deg));
  }
  ASSERT_GE(errors.size(), 15U);
  std::sort(errors.begin(), errors.end());
  const double median = errors[errors.size() / 2];
  std::printf("tilt error over %zu lines at 20 deg/s: median %.3f deg, max %.3f deg\n",
              errors.size(), median, errors.back());
  // Position reads are stamped when the unit samples (the query's bytes after the
  // write); the emulators act within their 2 ms loop period, i.e. up to 0.04 deg at
  // 20 deg/s on each side, a step is 0.013 deg: a median of 0.1 deg (5 ms) would mean a
  // stamp is off. The largest error allows a thread stalled on a loaded 2-core machine
  // (50 ms = 1 deg). Stamping mid-round-trip instead puts the median at 0.14 deg.
  EXPECT_LT(median, 0.1);
  EXPECT_LT(errors.back(), 1.0);
  EXPECT_EQ(laser.metrics().scans_rejected, 0U);
}

}  // namespace
}  // namespace patrol
