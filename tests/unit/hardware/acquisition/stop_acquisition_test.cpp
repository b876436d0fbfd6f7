// The acquisition routine and colourise() end to end on small simulated scenes built
// here, checked against the simulator's ground truth.
#include "hardware/acquisition/stop_acquisition.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "core/scan/colourise.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"
#include "tests/unit/hardware/box_room.hpp"

namespace patrol {
namespace {
using nlohmann::json;

using test::box_room;

/// Runs one stop with `params` at `T_world_robot` and colourises it with the rig's own
/// (true) mounting as calibration.
struct Recorded {
  RawScan raw;
  ColouriseResult result;
};

Recorded record(sim::SimRig& rig, const Transform& T_world_robot, const AcquisitionParams& params,
                const ColouriseParams& cparams = {}) {
  rig.teleport(T_world_robot);
  Recorded r;
  r.raw = acquire_stop(rig.devices(), params);
  r.raw.T_world_robot_true = rig.true_pose();
  r.result = colourise_scan(r.raw, rig.params().mounting, cparams);
  return r;
}

/// One sweep and one image, both straight ahead (pan 0), tilting from `from` to `to`.
AcquisitionParams straight_ahead(double tilt_from_deg, double tilt_to_deg) {
  AcquisitionParams params;
  params.sweep_pans_deg = {0.0};
  params.tilt_from_deg = tilt_from_deg;
  params.tilt_to_deg = tilt_to_deg;
  params.image_pans_deg = {0.0};
  return params;
}

int object_at(const Scan& scan, std::size_t i) {
  return static_cast<int>(scan.points.field(kObjectIdField)->values[i]);
}

TEST(StopAcquisition, BoxRoomReproducesItsPlanesWithinNoise) {
  const sim::World world = sim::build_world(sim::parse_scene(box_room(), "box"), "reference");
  sim::SimRig rig(world, {});
  AcquisitionParams params;    // the paper's three sweeps
  params.image_pans_deg = {};  // geometry only: no images needed
  const Transform T_world_robot = planar_pose(0.4, -0.3, 0.25);
  const Recorded r = record(rig, T_world_robot, params);
  const Scan& scan = r.result.scan;

  // Density of the paper's rig (Fig. 6): 0.25 deg steps, ~130 lines per 70 deg sweep.
  ASSERT_EQ(r.raw.sweeps.size(), 3U);
  // Simulated time: a 70 deg sweep at 10 deg/s with 0.05 s ramps takes 7.05 s, i.e. 132
  // lines at 18.75 Hz (+-1 for where the line clock falls, +1 for the line read while
  // the final position query runs); the whole stop takes over 21 s of simulated time.
  for (const RawSweep& s : r.raw.sweeps)
    EXPECT_NEAR(static_cast<double>(s.lines.size()), 132.0, 2.0);
  EXPECT_GT(rig.clock().now_s() - r.raw.stamp_s, 3 * 7.05);
  EXPECT_EQ(r.result.stats.lines_without_tilt, 0U);
  // Tens of thousands per sweep: every beam of every line meets a wall within 8 m.
  ASSERT_EQ(r.result.stats.points_per_sweep.size(), 3U);
  std::size_t total = 0;
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(r.result.stats.points_per_sweep[k], r.raw.sweeps[k].lines.size() * 401U);
    total += r.result.stats.points_per_sweep[k];
  }
  EXPECT_EQ(total, scan.points.size());

  struct Acc {
    double sum = 0.0, sum2 = 0.0, max = 0.0;
    std::size_t n = 0;
  };
  std::map<std::string, Acc> acc;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    const std::string& name = world.object_name(object_at(scan, i));
    ASSERT_TRUE(test::box_room_planes().count(name)) << name;
    const test::Plane& pl = test::box_room_planes().at(name);
    const Eigen::Vector3d p = T_world_robot * scan.points.positions[i].cast<double>();
    const double d = pl.normal.dot(p) - pl.offset;
    Acc& a = acc[name];
    a.sum += d;
    a.sum2 += d * d;
    a.max = std::max(a.max, std::abs(d));
    ++a.n;
  }
  for (const auto& [name, a] : acc) {
    SCOPED_TRACE(name);
    ASSERT_GT(a.n, 1000U);
    const double mean = a.sum / static_cast<double>(a.n);
    const double rms = std::sqrt(a.sum2 / static_cast<double>(a.n));
    // Range noise is 1 cm along the beam, so at most 1 cm across the plane; a tilt error
    // of 0.1 deg would already bias the far walls by ~5 mm, the mean must stay below 2.
    EXPECT_LT(std::abs(mean), 0.002);
    EXPECT_LT(rms, 0.0105);
    // 6 sigma of the range noise plus the 0.5 mm rounding to millimetres.
    EXPECT_LT(a.max, 0.061);
  }
}

TEST(StopAcquisition, SlowPanTiltLinesGetTheirMeasuredTilt) {
  const sim::World world = sim::build_world(sim::parse_scene(box_room(), "box"), "reference");
  sim::SimRigParams rp;
  // A unit far slower than commanded (2 instead of 10 deg/s) that also accelerates
  // gently, so its tilt is neither the command nor linear in time; queries are slow too.
  rp.pantilt.limits.max_tilt_speed_deg_s = 2.0;
  rp.pantilt.acceleration_deg_s2 = 1.0;
  rp.pantilt.query_s = 0.05;
  sim::SimRig rig(world, rp);
  AcquisitionParams params;
  params.sweep_pans_deg = {0.0};
  params.image_pans_deg = {};
  const Transform T_world_robot = planar_pose(0.0, 0.0, 0.0);
  const Recorded r = record(rig, T_world_robot, params);
  const RawSweep& s = r.raw.sweeps.at(0);
  // ~37 s at 2 deg/s with 2 s ramps: ~690 lines at 18.75 Hz.
  ASSERT_GT(s.lines.size(), 600U);

  double max_err = 0.0, max_naive_err = 0.0;
  const double t_start = s.pantilt.front().stamp_s;
  for (const LaserLine& line : s.lines) {
    const auto est = interpolate_pantilt(s.pantilt, line.stamp_s);
    ASSERT_TRUE(est.has_value());
    const double truth = rig.pantilt().true_position_at(line.stamp_s).tilt_deg;
    max_err = std::max(max_err, std::abs(est->tilt_deg - truth));
    // What assuming the commanded motion (10 deg/s from the start) would give.
    const double naive =
        std::min(params.tilt_from_deg + 10.0 * (line.stamp_s - t_start), params.tilt_to_deg);
    max_naive_err = std::max(max_naive_err, std::abs(naive - truth));
  }
  // Linear interpolation between samples 0.05 s apart under 1 deg/s^2 errs by at most
  // a h^2 / 8 = 0.0003 deg; positions are reported to 0.01 deg, so half of that plus margin.
  EXPECT_LT(max_err, 0.01);
  EXPECT_GT(max_naive_err, 20.0);  // the assumption would be badly wrong here

  // And the geometry is right: the floor stays flat within the range noise.
  const Scan& scan = r.result.scan;
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    if (world.object_name(object_at(scan, i)) != "floor") continue;
    sum += (T_world_robot * scan.points.positions[i].cast<double>()).z();
    ++n;
  }
  ASSERT_GT(n, 10000U);
  EXPECT_LT(std::abs(sum / static_cast<double>(n)), 0.002);
}

/// Colour distance, max over channels, in 8-bit levels.
int colour_diff(Rgb a, Rgb b) {
  return std::max({std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b)});
}

TEST(StopAcquisition, PosterPointsTakeThePosterColourAtTheirSpot) {
  const json poster = json::parse(R"([{"name": "poster", "material": "poster",
    "primitives": [{"type": "quad", "centre": [2.99, 0.0, 1.2], "size": [1.2, 0.9], "normal": [-1, 0, 0]}]}])");
  const sim::World world = sim::build_world(sim::parse_scene(box_room(poster), "box"), "reference");
  sim::SimRig rig(world, {});
  const AcquisitionParams params = straight_ahead(-20.0, 10.0);
  const Transform T_world_robot = planar_pose(0.5, 0.1, 0.05);
  const Recorded r = record(rig, T_world_robot, params);
  const Scan& scan = r.result.scan;
  const int poster_id = world.object_id("poster");
  const Transform T_world_camera = T_world_robot * scan.images.at(0).T_robot_camera;
  const Eigen::Vector3d c = T_world_camera.translation();
  const double px_angle = 1.0 / scan.images[0].camera.fx;  // radians per pixel

  std::size_t compared = 0, within = 0;
  double sum_diff = 0.0;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    if (object_at(scan, i) != poster_id) continue;
    ASSERT_TRUE(scan.points.is_coloured(i));  // nothing hides the poster from the camera
    // The printed colour where the camera's ray through this point meets the poster,
    // and around it (2 px): only spots away from a print edge are compared, since
    // bilinear sampling and the 1 cm range noise blur edges by design.
    const Eigen::Vector3d p = T_world_robot * scan.points.positions[i].cast<double>();
    const Eigen::Vector3d dir = (p - c).normalized();
    const Eigen::Vector3d side = dir.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d up = side.cross(dir);
    const auto centre = world.cast(c, dir, 10.0);
    ASSERT_TRUE(centre.has_value());
    bool uniform = true;
    for (const Eigen::Vector3d& off : {side, Eigen::Vector3d(-side), up, Eigen::Vector3d(-up)}) {
      const auto h = world.cast(c, (dir + 2.0 * px_angle * off).normalized(), 10.0);
      uniform = uniform && h && h->object_id == poster_id && h->colour == centre->colour;
    }
    if (!uniform) continue;
    const int d = colour_diff(scan.points.colours[i], centre->colour);
    sum_diff += d;
    ++compared;
    // Sensor noise sigma 2 levels per pixel, averaged over 4 pixels by bilinear
    // sampling; 10 levels is > 5 sigma, and the print's colours are >= 40 levels apart.
    if (d <= 10) ++within;
  }
  ASSERT_GT(compared, 2000U);
  EXPECT_GE(static_cast<double>(within) / static_cast<double>(compared), 0.995);
  EXPECT_LT(sum_diff / static_cast<double>(compared), 3.0);
}

struct OcclusionCase {
  const char* name;
  Transform T_pantilt_camera;  ///< where the camera sits relative to the laser
  json occluder;
};

/// Runs the parallax test: points on the east wall the laser sees but the camera does not
/// (ground truth by ray casting from the camera) must stay uncoloured.
void check_occlusion(const OcclusionCase& oc) {
  SCOPED_TRACE(oc.name);
  const sim::World world =
      sim::build_world(sim::parse_scene(box_room(json::array({oc.occluder})), "box"), "reference");
  sim::SimRigParams rp;
  rp.mounting.T_pantilt_camera = oc.T_pantilt_camera;
  sim::SimRig rig(world, rp);
  const AcquisitionParams params = straight_ahead(-25.0, 15.0);
  const Transform T_world_robot = planar_pose(0.0, 0.0, 0.0);
  const Recorded r = record(rig, T_world_robot, params);
  const Scan& scan = r.result.scan;
  const int wall = world.object_id("wall_east");
  const int occluder = world.object_id("occluder");
  const ScanImage& image = scan.images.at(0);
  const Transform T_world_camera = T_world_robot * image.T_robot_camera;
  const Eigen::Vector3d c = T_world_camera.translation();

  std::size_t hidden = 0, hidden_coloured = 0, seen = 0, seen_coloured = 0, blue = 0;
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    if (object_at(scan, i) != wall) continue;
    const Eigen::Vector3d p = T_world_robot * scan.points.positions[i].cast<double>();
    if (!image.camera.project(T_world_camera.inverse() * p)) continue;  // not in the image
    const auto h = world.cast(c, (p - c).normalized(), 10.0);
    ASSERT_TRUE(h.has_value());
    // 5 cm: points within that of an occluder edge are ambiguous at 1 cm range noise.
    const double clearance = (p - c).norm() - h->distance;
    const bool is_hidden = h->object_id == occluder && clearance > 0.05;
    const bool is_seen = h->object_id == wall;
    if (!is_hidden && !is_seen) continue;
    const bool coloured = scan.points.is_coloured(i);
    if (is_hidden) {
      ++hidden;
      hidden_coloured += coloured;
    } else {
      ++seen;
      seen_coloured += coloured;
    }
    if (coloured && colour_diff(scan.points.colours[i], Rgb{30, 30, 200}) < 60) ++blue;
  }
  // The laser sees a band of wall the camera does not (parallax over 0.2 m).
  ASSERT_GT(hidden, 500U);
  // Hidden points near the occluder's silhouette may pass the z-buffer test when no
  // occluder sample lands in their neighbourhood; at most 2 % may.
  EXPECT_LT(static_cast<double>(hidden_coloured) / static_cast<double>(hidden), 0.02);
  // Visible wall points are coloured except a margin around the occluder's silhouette.
  EXPECT_GT(static_cast<double>(seen_coloured) / static_cast<double>(seen), 0.95);
  // Hardly any wall point took the occluder's colour (the failure the test guards).
  EXPECT_LT(blue, hidden / 50 + 1);
}

TEST(StopAcquisition, PointsHiddenFromTheCameraStayUncoloured) {
  // The default rig: camera 0.2 m above the laser, so the parallax is vertical and a
  // horizontal beam at 1.1..1.2 m hides a band of the wall from the camera only.
  check_occlusion({"camera above laser, horizontal beam",
                   Calibration::default_T_pantilt_camera(0.2),
                   json::parse(R"({"name": "occluder", "material": "blue",
                     "primitives": [{"type": "box", "centre": [1.5, 0, 1.15], "size": [0.1, 3.0, 0.1]}]})")});
  // A camera 0.2 m beside the laser: a vertical pillar hides a vertical band.
  Transform side = Calibration::default_T_pantilt_camera(0.0);
  side.translation() = Eigen::Vector3d(0.0, 0.2, 0.0);
  check_occlusion(
      {"camera beside laser, pillar", side, json::parse(R"({"name": "occluder", "material": "blue",
                     "primitives": [{"type": "cylinder", "centre": [1.5, 0.1, 1.25], "radius": 0.08, "height": 2.5, "axis": [0, 0, 1]}]})")});
}

TEST(StopAcquisition, DeviceFaultsPropagateAsTypedErrors) {
  const sim::World world = sim::build_world(sim::parse_scene(box_room(), "box"), "reference");
  sim::SimRig rig(world, {});
  rig.teleport(planar_pose(0, 0, 0));
  rig.faults().laser = DeviceErrorKind::kDisconnected;
  try {
    acquire_stop(rig.devices());
    FAIL() << "no DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
    EXPECT_EQ(std::string(e.what()), "sim laser: disconnected: injected fault");
  }
  rig.faults().laser.reset();
  rig.faults().camera = DeviceErrorKind::kTimeout;
  AcquisitionParams params;
  params.sweep_pans_deg = {};
  EXPECT_THROW(acquire_stop(rig.devices(), params), DeviceError);
}

TEST(StopAcquisition, WithImagesOptionalAFailingCameraEndsTheImagesNotTheStop) {
  const sim::World world = sim::build_world(sim::parse_scene(box_room(), "box"), "reference");
  sim::SimRig rig(world, {});
  rig.teleport(planar_pose(0, 0, 0));
  rig.faults().camera = DeviceErrorKind::kTimeout;
  AcquisitionParams params = straight_ahead(-10.0, 10.0);
  params.image_pans_deg = {-30.0, 0.0, 30.0};
  params.images_optional = true;
  std::vector<std::string> steps;
  AcquisitionReport report;
  const RawScan raw = acquire_stop(
      rig.devices(), params,
      [&](std::string_view what, int done, int total) {
        steps.push_back(std::string(what) + " " + std::to_string(done) + "/" +
                        std::to_string(total));
      },
      &report);
  ASSERT_EQ(raw.sweeps.size(), 1U);
  // 20 deg at 10 deg/s: 2 s of lines at 18.75 Hz (0.25 deg), give or take the ends.
  EXPECT_NEAR(static_cast<double>(raw.sweeps[0].lines.size()), 37.5, 2.0);
  EXPECT_TRUE(raw.images.empty());
  ASSERT_TRUE(report.camera_failure);
  EXPECT_EQ(std::string(report.camera_failure->what()), "sim camera: timeout: injected fault");
  // The sweep, then one step for all skipped images: progress still reaches its total.
  EXPECT_EQ(steps, (std::vector<std::string>{"sweep 1/4", "images skipped (camera failed) 4/4"}));

  rig.faults().camera.reset();
  AcquisitionReport fine;
  const RawScan seen = acquire_stop(rig.devices(), params, {}, &fine);
  EXPECT_EQ(seen.images.size(), 3U);
  EXPECT_FALSE(fine.camera_failure);
}

}  // namespace
}  // namespace patrol
