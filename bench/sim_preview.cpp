// Renders one camera image of a scene from a robot pose with the rig's default
// calibration (core/scan/calibration.hpp), and times it: a by-hand tool to look at scenes
// while writing them and to measure render speed (patrolctl sim render is the user-facing
// command). Renders on the calling thread only, so the CPU time is one core's.
//
//   sim_preview SCENE VARIANT x y yaw_deg OUT.png [--pan DEG] [--tilt DEG] [--repeats N]
//               [--scale S] [--no-shadows]
//
// --scale shrinks the written image (INTER_AREA), not the rendered one.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/scan/calibration.hpp"
#include "hardware/sim/world.hpp"

namespace {

double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 7) {
    std::fprintf(stderr,
                 "usage: %s SCENE VARIANT x y yaw_deg OUT.png [--pan DEG] [--tilt DEG] "
                 "[--repeats N] [--scale S] [--no-shadows]\n",
                 argv[0]);
    return 2;
  }
  double pan = 0.0;
  double tilt = -5.0;  // the paper's image tilt (Sec. VI-B)
  int repeats = 1;
  double scale = 1.0;
  patrol::sim::WorldOptions world_options;
  for (int i = 7; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--pan" && has_value) {
      pan = std::atof(argv[++i]);
    } else if (a == "--tilt" && has_value) {
      tilt = std::atof(argv[++i]);
    } else if (a == "--repeats" && has_value) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--scale" && has_value) {
      scale = std::atof(argv[++i]);
    } else if (a == "--no-shadows") {
      world_options.shadows = false;
    } else {
      std::fprintf(stderr, "unknown or incomplete option %s\n", a.c_str());
      return 2;
    }
  }
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const patrol::sim::Scene scene = patrol::sim::load_scene(argv[1]);
  const auto t1 = Clock::now();
  const patrol::sim::World world = patrol::sim::build_world(scene, argv[2], world_options);
  const patrol::Calibration calib;
  const patrol::Transform T_world_camera =
      patrol::planar_pose(std::atof(argv[3]), std::atof(argv[4]),
                          std::atof(argv[5]) * std::numbers::pi / 180.0) *
      patrol::T_robot_camera(calib, pan, tilt);
  std::vector<double> wall_ms;
  std::vector<double> cpu_ms;
  cv::Mat img;
  for (int i = 0; i < repeats; ++i) {
    const auto a = Clock::now();
    const double c0 = thread_cpu_ms();
    img = world.render(calib.camera, T_world_camera, {});
    cpu_ms.push_back(thread_cpu_ms() - c0);
    wall_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
  }
  if (scale != 1.0) cv::resize(img, img, cv::Size(), scale, scale, cv::INTER_AREA);
  if (!cv::imwrite(argv[6], img, {cv::IMWRITE_PNG_COMPRESSION, 9})) {
    std::fprintf(stderr, "cannot write %s\n", argv[6]);
    return 1;
  }
  const patrol::sim::WorldBuildStats& b = world.build_stats();
  std::printf(
      "%zu primitives, %zu BVH nodes, %zu light map samples; load %.0f ms, textures %.0f ms, "
      "BVH %.2f ms, light maps %.0f ms\n"
      "render %dx%d: cpu median %.0f ms (min %.0f, max %.0f), wall median %.0f ms, n=%d\n",
      world.primitive_count(), world.bvh_node_count(), world.lightmap_samples(),
      std::chrono::duration<double, std::milli>(t1 - t0).count(), 1e3 * b.textures_s, 1e3 * b.bvh_s,
      1e3 * b.lightmaps_s, calib.camera.width, calib.camera.height, median(cpu_ms),
      *std::min_element(cpu_ms.begin(), cpu_ms.end()),
      *std::max_element(cpu_ms.begin(), cpu_ms.end()), median(wall_ms), repeats);
  return 0;
}
