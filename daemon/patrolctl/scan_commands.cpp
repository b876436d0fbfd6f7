#include <chrono>
#include <iostream>

#include "core/cloud/ply.hpp"
#include "core/cloud/transform.hpp"
#include "core/scan/colourise.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "hardware/dataset/dataset.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

int scan_colourise(const std::vector<std::string>& args) {
  std::string dir, out, frame = "robot";
  long long k = -1;
  int decimate = 1;
  po::options_description opt("options");
  opt.add_options()("dataset", po::value<std::string>()->required(), "dataset directory")(
      "scan", po::value(&k)->required(), "scan index K (0-based, recording order)")(
      "out", po::value<std::string>()->required(), "PLY file to write")(
      "frame", po::value<std::string>(), "robot (default), odom, or world (ground truth)")(
      "decimate", po::value(&decimate), "keep every N-th point (default 1: all)")(
      "no-laser-shadow", "occlusion by the z-buffer alone (ColouriseParams::laser_shadow off)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl scan colourise --dataset DIR --scan K --out FILE.ply [--frame F] "
             "[--decimate N] [--no-laser-shadow]"))
    return 0;
  dir = option(vm, "dataset");
  out = option(vm, "out");
  frame = option(vm, "frame", frame);
  if (frame != "robot" && frame != "odom" && frame != "world")
    throw UsageError("--frame: must be robot, odom or world, got '" + frame + "'");
  if (decimate < 1) throw UsageError("--decimate: must be at least 1");
  const DatasetReader reader(dir);
  if (k < 0 || static_cast<std::size_t>(k) >= reader.size()) {
    throw UsageError("--scan: " + std::to_string(k) + " is not a scan of " + dir + " (it has " +
                     std::to_string(reader.size()) + ", 0-based)");
  }
  const RawScan raw = reader.read(static_cast<std::size_t>(k));
  const auto t0 = std::chrono::steady_clock::now();
  ColouriseParams params;
  params.laser_shadow = vm.count("no-laser-shadow") == 0;
  ColouriseResult r = colourise_scan(raw, reader.info().calibration, params);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  PointCloud cloud = std::move(r.scan.points);
  if (decimate > 1) {
    std::vector<std::size_t> keep;
    for (std::size_t i = 0; i < cloud.size(); i += static_cast<std::size_t>(decimate))
      keep.push_back(i);
    cloud = cloud.select(keep);
  }
  if (frame == "odom") transform_in_place(cloud, raw.T_odom_robot);
  if (frame == "world") {
    if (!raw.T_world_robot_true) throw UsageError("--frame world: scan has no true pose");
    transform_in_place(cloud, *raw.T_world_robot_true);
  }
  write_ply(std::filesystem::path(out), cloud);
  const ColouriseStats& s = r.stats;
  const double coloured =
      s.points ? 100.0 * static_cast<double>(s.coloured) / static_cast<double>(s.points) : 0.0;
  std::string per_sweep;
  for (std::size_t n : s.points_per_sweep)
    per_sweep += (per_sweep.empty() ? "" : " + ") + std::to_string(n);
  if (!per_sweep.empty()) per_sweep = " = " + per_sweep + " per sweep";
  std::cout << "scan " << raw.id << ": " << s.points << " points" << per_sweep << " (" << s.lines
            << " lines, " << s.lines_without_tilt << " without tilt), " << s.coloured
            << " coloured (" << coloured << " %), " << s.occluded << " hidden from the camera, "
            << s.laser_shadow_refused << " refused by the laser shadow in some image, "
            << s.outside_images << " outside every image; colourised in " << ms << " ms; wrote "
            << cloud.size() << " points to " << out << "\n";
  return 0;
}

}  // namespace patrol::cli
