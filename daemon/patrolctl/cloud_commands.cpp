// patrolctl cloud render: a PLY cloud drawn as a PNG (z-buffered splats seen from a
// virtual camera), so a reader can look at a cloud without a 3D viewer.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/ply.hpp"
#include "core/cloud/transform.hpp"
#include "daemon/patrolctl/cli.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

/// The q-quantile of `v` (0 <= q <= 1); `v` is reordered.
float quantile(std::vector<float>& v, double q) {
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

/// The camera (OpenCV optical frame) at `eye` looking at `target`; `up` is the world
/// direction that appears upwards in the image.
Transform look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                  const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Transform T = Transform::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

}  // namespace

int cloud_render(const std::vector<std::string>& args) {
  std::string view = "oblique", size = "1200x900";
  double max_z = std::numeric_limits<double>::infinity();
  double azimuth_deg = 200.0;
  double point_px = 2.0;
  po::options_description opt("options");
  opt.add_options()("in", po::value<std::string>()->required(), "PLY file")(
      "out", po::value<std::string>()->required(), "PNG file to write")(
      "view", po::value<std::string>(), "oblique (default) or top")(
      "size", po::value<std::string>(), "image size WxH (default 1200x900)")(
      "max-z", po::value(&max_z), "drop points above this height, m (e.g. the ceiling)")(
      "azimuth", po::value(&azimuth_deg),
      "oblique view: direction the viewer stands in, degrees about z (default 200)")(
      "point-size", po::value(&point_px), "splat size at the median depth, pixels (default 2)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl cloud render --in FILE.ply --out FILE.png [--view oblique|top] "
             "[--max-z M] [--size WxH]"))
    return 0;
  const std::string in = option(vm, "in");
  const std::string out = option(vm, "out");
  view = option(vm, "view", view);
  size = option(vm, "size", size);
  if (view != "oblique" && view != "top")
    throw UsageError("--view: must be oblique or top, got '" + view + "'");
  int w = 0, h = 0;
  if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16)
    throw UsageError("--size: expected WxH (at least 16x16), got '" + size + "'");
  if (!(point_px > 0.0)) throw UsageError("--point-size: must be positive");
  if (!std::filesystem::exists(in)) throw UsageError("--in: no file '" + in + "'");

  const PointCloud cloud = read_ply(std::filesystem::path(in));
  std::vector<std::size_t> keep;
  for (std::size_t i = 0; i < cloud.size(); ++i)
    if (static_cast<double>(cloud.positions[i].z()) <= max_z) keep.push_back(i);
  if (keep.empty()) throw UsageError("--in: no points to draw (below --max-z)");

  // Frame the middle 98 % of the points, so a few far returns do not shrink the view.
  Eigen::Vector3d lo, hi;
  for (int a = 0; a < 3; ++a) {
    std::vector<float> c;
    c.reserve(keep.size());
    for (std::size_t i : keep) c.push_back(cloud.positions[i][a]);
    lo[a] = static_cast<double>(quantile(c, 0.01));
    hi[a] = static_cast<double>(quantile(c, 0.99));
  }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5, 0.5 * (hi - lo).head<2>().norm());
  const double hfov = 60.0 * std::numbers::pi / 180.0;
  const PinholeCamera cam = PinholeCamera::from_fov(w, h, hfov);
  const double distance = radius / std::tan(0.5 * hfov) * 1.05;
  Transform T_world_camera;
  if (view == "top") {
    T_world_camera = look_at(centre + Eigen::Vector3d(0, 0, distance + hi.z() - centre.z()), centre,
                             Eigen::Vector3d::UnitX());
  } else {
    const double az = azimuth_deg * std::numbers::pi / 180.0;
    const double elevation = 50.0 * std::numbers::pi / 180.0;
    const Eigen::Vector3d dir(std::cos(elevation) * std::cos(az),
                              std::cos(elevation) * std::sin(az), std::sin(elevation));
    T_world_camera = look_at(centre + distance * dir, centre, Eigen::Vector3d::UnitZ());
  }
  const Transform T_camera_world = T_world_camera.inverse();

  // Splats far points smaller, near ones larger; a z-buffer keeps the nearest.
  struct Splat {
    Eigen::Vector2d px;
    double depth;
    cv::Vec3b bgr;
  };
  std::vector<Splat> splats;
  std::vector<float> depths;
  for (std::size_t i : keep) {
    const Eigen::Vector3d pc = T_camera_world * cloud.positions[i].cast<double>();
    const auto px = cam.project(pc, 0.05);
    if (!px) continue;
    // Uncoloured points (no camera saw them) in a flat blue-grey, so they stand out.
    cv::Vec3b bgr(150, 120, 110);
    if (cloud.is_coloured(i)) bgr = {cloud.colours[i].b, cloud.colours[i].g, cloud.colours[i].r};
    splats.push_back({*px, pc.z(), bgr});
    depths.push_back(static_cast<float>(pc.z()));
  }
  if (splats.empty()) throw UsageError("--in: no point in view");
  const double median_depth = static_cast<double>(quantile(depths, 0.5));
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat zbuf(h, w, CV_32F, cv::Scalar(std::numeric_limits<double>::infinity()));
  std::size_t coloured = 0;
  for (std::size_t i : keep) coloured += cloud.is_coloured(i) ? 1U : 0U;
  for (const Splat& s : splats) {
    const int r =
        std::clamp(static_cast<int>(std::lround(0.5 * point_px * median_depth / s.depth)), 0, 6);
    const int u0 = static_cast<int>(std::lround(s.px.x()));
    const int v0 = static_cast<int>(std::lround(s.px.y()));
    for (int v = std::max(0, v0 - r); v <= std::min(h - 1, v0 + r); ++v) {
      for (int u = std::max(0, u0 - r); u <= std::min(w - 1, u0 + r); ++u) {
        float& z = zbuf.at<float>(v, u);
        if (s.depth < static_cast<double>(z)) {
          z = static_cast<float>(s.depth);
          image.at<cv::Vec3b>(v, u) = s.bgr;
        }
      }
    }
  }
  char caption[160];
  std::snprintf(caption, sizeof caption, "%s  %zu points, %.1f %% coloured (blue-grey: not)",
                std::filesystem::path(in).filename().c_str(), keep.size(),
                100.0 * static_cast<double>(coloured) / static_cast<double>(keep.size()));
  cv::putText(image, caption, {10, h - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1,
              cv::LINE_AA);
  if (!cv::imwrite(out, image)) throw std::runtime_error("cannot write " + out);
  std::printf("drew %zu of %zu points (%s view) into %s\n", splats.size(), cloud.size(),
              view.c_str(), out.c_str());
  return 0;
}

}  // namespace patrol::cli
