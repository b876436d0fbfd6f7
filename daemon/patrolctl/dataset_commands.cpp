#include <cstdio>
#include <filesystem>
#include <iostream>

#include "daemon/patrolctl/cli.hpp"
#include "hardware/dataset/dataset.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

int dataset_import_rgbd(const std::vector<std::string>& args) {
  std::string in, out, intrinsics, size = "640x480";
  double scale = 0.0;
  po::options_description opt("options");
  opt.add_options()("in", po::value<std::string>()->required(),
                    "folder with color/N.png, depth/N.{png,pgm}")(
      "out", po::value<std::string>()->required(), "dataset directory to create")(
      "intrinsics", po::value<std::string>()->required(), "fx,fy,cx,cy in pixels")(
      "depth-scale", po::value(&scale)->required(), "raw depth value of 1 m (mm: 1000, TUM: 5000)")(
      "size", po::value<std::string>(), "image size WxH (default 640x480)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl dataset import-rgbd --in DIR --out DIR --intrinsics fx,fy,cx,cy "
             "--depth-scale S"))
    return 0;
  in = option(vm, "in");
  out = option(vm, "out");
  intrinsics = option(vm, "intrinsics");
  size = option(vm, "size", size);
  const auto k = parse_numbers(intrinsics, 4, "intrinsics");
  int w = 0, h = 0;
  if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0)
    throw UsageError("--size: expected WxH, got '" + size + "'");
  if (!(scale > 0.0)) throw UsageError("--depth-scale: must be positive");
  if (!std::filesystem::is_directory(in)) throw UsageError("--in: no directory '" + in + "'");
  RgbdImportOptions o;
  o.camera = PinholeCamera{k[0], k[1], k[2], k[3], w, h};
  o.depth_units_per_m = scale;
  const std::size_t n = import_rgbd_folder(in, out, o);
  std::cout << "imported " << n << " RGB-D frames into " << out << "\n";
  return 0;
}

int dataset_check(const std::vector<std::string>& args) {
  std::string dir;
  po::options_description opt("options");
  opt.add_options()("dataset", po::value<std::string>()->required(), "dataset directory");
  po::variables_map vm;
  if (!parse(args, opt, vm, "patrolctl dataset check --dataset DIR")) return 0;
  dir = option(vm, "dataset");
  const DatasetReader reader(dir);
  Progress progress("checking", static_cast<int>(reader.size()));
  std::size_t lines = 0, images = 0;
  for (std::size_t k = 0; k < reader.size(); ++k) {
    const RawScan raw = reader.read(k);
    for (const auto& s : raw.sweeps) lines += s.lines.size();
    images += raw.images.size() + (raw.rgbd ? 1 : 0);
    progress.update(static_cast<int>(k + 1), raw.id);
  }
  progress.finish();
  std::cout << dir << ": " << reader.size() << " scans, " << lines << " laser lines, " << images
            << " images: valid\n";
  return 0;
}

}  // namespace patrol::cli
