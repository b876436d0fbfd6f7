#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <numbers>
#include <opencv2/imgcodecs.hpp>

#include "daemon/patrolctl/cli.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "hardware/dataset/dataset.hpp"
#include "hardware/sim/devices/sim_rig.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/world.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

/// The scene and the world of `variant`, with unknown names reported as usage errors.
struct LoadedWorld {
  sim::Scene scene;
  sim::World world;
};

LoadedWorld load(const std::string& scene_file, const std::string& variant) {
  if (!std::filesystem::exists(scene_file))
    throw UsageError("--scene: no file '" + scene_file + "'");
  sim::Scene scene = sim::load_scene(scene_file);
  if (!scene.find_variant(variant)) {
    std::string known;
    for (const auto& v : scene.variants) known += (known.empty() ? "" : ", ") + v.name;
    throw UsageError("--variant: scene has no variant '" + variant + "' (it has: " + known + ")");
  }
  sim::World world = sim::build_world(scene, variant);
  return {std::move(scene), std::move(world)};
}

}  // namespace

int sim_record(const std::vector<std::string>& args) {
  int poses = -1;
  int first = 0;
  unsigned long long seed = 1;
  po::options_description opt("options");
  opt.add_options()("scene", po::value<std::string>()->required(), "scene JSON file")(
      "variant", po::value<std::string>()->required(), "scene variant (e.g. reference, changed)")(
      "route", po::value<std::string>()->required(), "route of the scene (e.g. reference, patrol)")(
      "out", po::value<std::string>()->required(), "dataset directory to create")(
      "poses", po::value(&poses), "record only the first N poses of the route")(
      "first", po::value(&first), "start at pose K of the route (default 0)")(
      "seed", po::value(&seed), "seed of all sensor noise and odometry drift (default 1)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl sim record --scene FILE --variant NAME --route NAME --out DIR "
             "[--poses N] [--first K] [--seed S]"))
    return 0;
  const std::string scene_file = option(vm, "scene");
  const std::string variant = option(vm, "variant");
  const std::string route_name = option(vm, "route");
  const std::string out = option(vm, "out");
  if (vm.count("poses") && poses < 1) throw UsageError("--poses: must be at least 1");
  if (first < 0) throw UsageError("--first: must not be negative");
  if (std::filesystem::exists(std::filesystem::path(out) / "dataset.json"))
    throw UsageError("--out: '" + out + "' holds a dataset already");

  const LoadedWorld lw = load(scene_file, variant);
  const auto route_it = lw.scene.routes.find(route_name);
  if (route_it == lw.scene.routes.end()) {
    std::string known;
    for (const auto& [name, r] : lw.scene.routes) known += (known.empty() ? "" : ", ") + name;
    throw UsageError("--route: scene has no route '" + route_name + "' (it has: " + known + ")");
  }
  const auto& route = route_it->second;
  if (static_cast<std::size_t>(first) >= route.size()) {
    throw UsageError("--first: route '" + route_name + "' has " + std::to_string(route.size()) +
                     " poses");
  }
  const std::size_t end = poses < 0 ? route.size()
                                    : std::min(route.size(), static_cast<std::size_t>(first) +
                                                                 static_cast<std::size_t>(poses));

  sim::SimRigParams rig_params;
  rig_params.seed = seed;
  sim::SimRig rig(lw.world, rig_params);
  DatasetInfo info;
  info.source = "simulation: scene " + scene_file + ", variant " + variant + ", route " +
                route_name + ", seed " + std::to_string(seed);
  info.calibration = rig_params.mounting;
  for (std::size_t i = 0; i < lw.world.object_names().size(); ++i)
    info.object_names[static_cast<std::int32_t>(i)] = lw.world.object_names()[i];
  DatasetWriter writer(out, info);

  const AcquisitionParams params;
  const int total = static_cast<int>((end - static_cast<std::size_t>(first)) *
                                     (params.sweep_pans_deg.size() + params.image_pans_deg.size()));
  Progress progress("recording", total);
  int done_before = 0;
  const auto t_all = std::chrono::steady_clock::now();
  for (std::size_t k = static_cast<std::size_t>(first); k < end; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    rig.teleport(planar_pose(route[k].x, route[k].y, route[k].yaw));
    const std::string pose_label = "pose " + std::to_string(k);
    RawScan raw = acquire_stop(rig.devices(), params, [&](std::string_view what, int done, int) {
      progress.update(done_before + done, pose_label + " " + std::string(what));
    });
    done_before += static_cast<int>(params.sweep_pans_deg.size() + params.image_pans_deg.size());
    char id[32];
    std::snprintf(id, sizeof id, "%06zu", k);
    raw.id = id;
    raw.T_world_robot_true = rig.true_pose();
    writer.add(raw);
    std::size_t lines = 0;
    for (const auto& s : raw.sweeps) lines += s.lines.size();
    if (!isatty(1)) {
      std::printf("pose %zu: %zu lines, %zu images, %.2f s simulated, %.2f s wall\n", k, lines,
                  raw.images.size(), rig.clock().now_s() - raw.stamp_s, seconds_since(t0));
    }
  }
  progress.finish();
  std::printf("recorded %zu poses into %s in %.1f s\n", writer.size(), out.c_str(),
              seconds_since(t_all));
  return 0;
}

int sim_render(const std::vector<std::string>& args) {
  double pan = 0.0, tilt = -5.0;
  unsigned long long seed = 1;
  po::options_description opt("options");
  opt.add_options()("scene", po::value<std::string>()->required(), "scene JSON file")(
      "variant", po::value<std::string>()->required(), "scene variant")(
      "pose", po::value<std::string>()->required(),
      "robot pose x,y,yaw (metres, metres, degrees, as in a scene file's routes)")(
      "out", po::value<std::string>()->required(), "PNG file to write")(
      "pan", po::value(&pan), "pan-tilt pan, degrees (default 0)")(
      "tilt", po::value(&tilt), "pan-tilt tilt, degrees (default -5, the paper's image tilt)")(
      "seed", po::value(&seed), "sensor noise seed (default 1)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl sim render --scene FILE --variant NAME --pose x,y,yaw --out FILE.png "
             "[--pan DEG] [--tilt DEG]"))
    return 0;
  const auto pose = parse_numbers(option(vm, "pose"), 3, "pose");
  const std::string out = option(vm, "out");
  const LoadedWorld lw = load(option(vm, "scene"), option(vm, "variant"));
  const Calibration calib;
  const Transform T_world_camera =
      planar_pose(pose[0], pose[1], pose[2] * std::numbers::pi / 180.0) *
      T_robot_camera(calib, pan, tilt);
  sim::RenderOptions ro;
  ro.seed = seed;
  const auto t0 = std::chrono::steady_clock::now();
  const cv::Mat image = lw.world.render(calib.camera, T_world_camera, ro);
  const double render_s = seconds_since(t0);
  if (!cv::imwrite(out, image)) throw std::runtime_error("cannot write " + out);
  std::printf("rendered %dx%d in %.3f s, wrote %s\n", image.cols, image.rows, render_s,
              out.c_str());
  return 0;
}

}  // namespace patrol::cli
