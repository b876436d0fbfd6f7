// Evaluation driver: how well colourise_scan's parallax occlusion test (z-buffer of the
// laser depths, core/scan/colourise.hpp) agrees with the simulator's ground truth
// visibility on one stop of a scene, and what a stop costs.
//
//   colourise_visibility SCENE.json [VARIANT] [ROUTE] [POSE] [SEED]
//
// For every laser point the truth is a ray cast from each image's camera centre towards
// the point: visible in that image when the first surface is within `kTolerance` of the
// point (range noise is 1 cm), hidden when it lies more than that in front of it.
// Reported, for the z-buffer alone and with the laser-shadow test: points coloured
// although every image that contains them is hidden (missed occlusions: a wrong colour),
// and points left uncoloured although some image sees them (over-rejections: a lost
// colour).
#include <chrono>
#include <cstdio>
#include <string>

#include "core/scan/colourise.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace {

constexpr double kTolerance = 0.05;  ///< m: 5 sigma of the range noise

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace patrol;
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SCENE.json [VARIANT] [ROUTE] [POSE] [SEED]\n", argv[0]);
    return 2;
  }
  const std::string variant = argc > 2 ? argv[2] : "reference";
  const std::string route_name = argc > 3 ? argv[3] : "reference";
  const std::size_t pose = argc > 4 ? std::stoul(argv[4]) : 0;
  const std::uint64_t seed = argc > 5 ? std::stoull(argv[5]) : 1;
  const sim::Scene scene = sim::load_scene(argv[1]);
  const sim::World world = sim::build_world(scene, variant);
  const auto& route = scene.routes.at(route_name);
  if (pose >= route.size()) {
    std::fprintf(stderr, "route %s has %zu poses\n", route_name.c_str(), route.size());
    return 2;
  }

  sim::SimRigParams params;
  params.seed = seed;
  sim::SimRig rig(world, params);
  rig.teleport(planar_pose(route[pose].x, route[pose].y, route[pose].yaw));
  auto t0 = std::chrono::steady_clock::now();
  const RawScan raw = acquire_stop(rig.devices());
  const double acquire_s = since(t0);
  std::printf("pose %zu of route %s (%s), seed %llu; acquire %.2f s wall (%.1f s simulated)\n",
              pose, route_name.c_str(), variant.c_str(), static_cast<unsigned long long>(seed),
              acquire_s, rig.clock().now_s() - raw.stamp_s);
  // The z-buffer alone, then with the laser-shadow test (ColouriseParams::laser_shadow).
  for (const bool shadow : {false, true}) {
    ColouriseParams cparams;
    cparams.laser_shadow = shadow;
    std::printf("\n%s\n", shadow ? "with the laser shadow" : "z-buffer alone");
    t0 = std::chrono::steady_clock::now();
    const ColouriseResult r = colourise_scan(raw, params.mounting, cparams);
    const double colourise_s = since(t0);

    const Scan& scan = r.scan;
    const Transform& T_world_robot = rig.true_pose();
    std::size_t in_image = 0, truly_visible = 0, truly_hidden = 0, ambiguous = 0;
    std::size_t coloured_visible = 0, coloured_hidden = 0, uncoloured_visible = 0;
    std::size_t uncoloured_hidden = 0;
    for (std::size_t i = 0; i < scan.points.size(); ++i) {
      const Eigen::Vector3d p_robot = scan.points.positions[i].cast<double>();
      const Eigen::Vector3d p = T_world_robot * p_robot;
      bool any_image = false, any_visible = false, any_unclear = false;
      for (const ScanImage& image : scan.images) {
        if (!image.camera.project(image.T_robot_camera.inverse() * p_robot)) continue;
        any_image = true;
        const Eigen::Vector3d c = T_world_robot * image.T_robot_camera.translation();
        const double d = (p - c).norm();
        const auto hit = world.cast(c, (p - c) / d, d + 1.0);
        if (!hit || hit->distance > d - kTolerance) {
          any_visible = true;
        } else if (hit->distance > d - 2.0 * kTolerance) {
          any_unclear = true;
        }
      }
      if (!any_image) continue;
      ++in_image;
      const bool coloured = scan.points.is_coloured(i);
      if (any_visible) {
        ++truly_visible;
        (coloured ? coloured_visible : uncoloured_visible)++;
      } else if (any_unclear) {
        ++ambiguous;
      } else {
        ++truly_hidden;
        (coloured ? coloured_hidden : uncoloured_hidden)++;
      }
    }

    const ColouriseStats& s = r.stats;
    auto pct = [](std::size_t a, std::size_t b) {
      return b ? 100.0 * static_cast<double>(a) / static_cast<double>(b) : 0.0;
    };
    std::printf("points %zu (", s.points);
    for (std::size_t k = 0; k < s.points_per_sweep.size(); ++k)
      std::printf("%s%zu", k ? " + " : "", s.points_per_sweep[k]);
    std::printf(" per sweep), coloured %zu (%.1f %%), hidden %zu, outside images %zu\n", s.coloured,
                pct(s.coloured, s.points), s.occluded, s.outside_images);
    std::printf("in some image: %zu; truth: visible %zu, hidden %zu, within %.0f-%.0f cm %zu\n",
                in_image, truly_visible, truly_hidden, 100 * kTolerance, 200 * kTolerance,
                ambiguous);
    std::printf("missed occlusions (coloured, hidden from every image): %zu = %.2f %% of hidden\n",
                coloured_hidden, pct(coloured_hidden, truly_hidden));
    std::printf("over-rejections (uncoloured, some image sees it): %zu = %.2f %% of visible\n",
                uncoloured_visible, pct(uncoloured_visible, truly_visible));
    std::printf("correct: %zu coloured visible, %zu uncoloured hidden\n", coloured_visible,
                uncoloured_hidden);
    std::printf("time: colourise %.3f s\n", colourise_s);
  }
  return 0;
}
