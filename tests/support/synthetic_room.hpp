#pragma once

// A small ray-cast world for the visibility and detection tests: a room of axis-aligned
// solid boxes (walls, floor, furniture), each painted by a function of the surface point,
// scanned by an ideal spherical range sensor and seen by a pinhole camera. Seeded, so
// every run sees the same points.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"

namespace patrol::synthetic {

using Paint = std::function<Rgb(const Eigen::Vector3d& p)>;

inline Paint solid(Rgb c) {
  return [c](const Eigen::Vector3d&) { return c; };
}

struct Solid {
  std::string name;
  Eigen::AlignedBox3d box;
  Paint paint;
  int id = 0;
};

struct Hit {
  double t = 0.0;
  Eigen::Vector3d point;
  int solid = -1;  ///< index into Room::solids
};

/// A world of boxes. The room's shell is six slabs 0.1 m thick around the interior
/// [0, size.x] x [0, size.y] x [0, size.z].
struct Room {
  std::vector<Solid> solids;

  int next_id = 0;  ///< ids stay unique when solids are removed and added

  void add(std::string name, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, Paint paint) {
    solids.push_back({std::move(name), Eigen::AlignedBox3d(lo, hi), std::move(paint), next_id++});
  }

  void remove(const std::string& name) {
    std::erase_if(solids, [&](const Solid& s) { return s.name == name; });
  }

  Solid* find(const std::string& name) {
    for (Solid& s : solids) {
      if (s.name == name) return &s;
    }
    return nullptr;
  }

  /// The nearest surface along origin + t dir (dir unit), t > 1 mm.
  std::optional<Hit> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) const {
    std::optional<Hit> best;
    for (std::size_t i = 0; i < solids.size(); ++i) {
      const Eigen::AlignedBox3d& b = solids[i].box;
      double t0 = 0.0;
      double t1 = std::numeric_limits<double>::infinity();
      bool miss = false;
      for (int k = 0; k < 3 && !miss; ++k) {
        if (std::abs(dir[k]) < 1e-12) {
          miss = origin[k] < b.min()[k] || origin[k] > b.max()[k];
          continue;
        }
        double a = (b.min()[k] - origin[k]) / dir[k];
        double c = (b.max()[k] - origin[k]) / dir[k];
        if (a > c) std::swap(a, c);
        t0 = std::max(t0, a);
        t1 = std::min(t1, c);
        miss = t0 > t1;
      }
      if (miss || t0 < 1e-3) continue;
      if (!best || t0 < best->t) best = Hit{t0, origin + t0 * dir, static_cast<int>(i)};
    }
    return best;
  }

  Rgb colour_at(const Hit& h) const {
    return solids[static_cast<std::size_t>(h.solid)].paint(h.point);
  }
};

/// A room of the given interior size with a grey floor, light walls and ceiling.
inline Room shell(const Eigen::Vector3d& size) {
  Room r;
  const double w = 0.1;
  const double x = size.x();
  const double y = size.y();
  const double z = size.z();
  r.add("floor", {-w, -w, -w}, {x + w, y + w, 0.0}, solid({110, 110, 120}));
  r.add("ceiling", {-w, -w, z}, {x + w, y + w, z + w}, solid({230, 230, 230}));
  r.add("wall_x0", {-w, 0.0, 0.0}, {0.0, y, z}, solid({200, 190, 170}));
  r.add("wall_x1", {x, 0.0, 0.0}, {x + w, y, z}, solid({170, 190, 200}));
  r.add("wall_y0", {0.0, -w, 0.0}, {x, 0.0, z}, solid({190, 200, 170}));
  r.add("wall_y1", {0.0, y, 0.0}, {x, y + w, z}, solid({200, 170, 190}));
  return r;
}

/// A spherical scan from `origin` (world frame): azimuth all round in steps of
/// `az_step_deg`, elevation [el_min, el_max] in steps of `el_step_deg`; range noise
/// N(0, noise_m) along the ray. Returns the points in the world frame, coloured, with a
/// field "solid" (the id of the solid hit).
inline PointCloud scan_grid(const Room& room, const Eigen::Vector3d& origin, double az_step_deg,
                            double el_step_deg, double noise_m, std::uint32_t seed,
                            double el_min_deg, double el_max_deg) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  std::vector<float> ids;
  const double deg = std::numbers::pi / 180.0;
  for (double el = el_min_deg; el <= el_max_deg + 1e-9; el += el_step_deg) {
    for (double az = -180.0; az < 180.0 - 1e-9; az += az_step_deg) {
      const Eigen::Vector3d dir(std::cos(el * deg) * std::cos(az * deg),
                                std::cos(el * deg) * std::sin(az * deg), std::sin(el * deg));
      const std::optional<Hit> h = room.cast(origin, dir);
      if (!h) continue;
      const double range = h->t + noise_m * gauss(rng);
      cloud.push_back((origin + range * dir).cast<float>(), room.colour_at(*h));
      ids.push_back(static_cast<float>(room.solids[static_cast<std::size_t>(h->solid)].id));
    }
  }
  cloud.add_field("solid").values = std::move(ids);
  return cloud;
}

/// scan_grid with the same step in azimuth and elevation.
inline PointCloud scan(const Room& room, const Eigen::Vector3d& origin, double step_deg,
                       double noise_m, std::uint32_t seed, double el_min_deg = -50.0,
                       double el_max_deg = 40.0) {
  return scan_grid(room, origin, step_deg, step_deg, noise_m, seed, el_min_deg, el_max_deg);
}

/// The image a pinhole camera at T_world_camera (OpenCV optical frame) sees: BGR, one
/// ray per pixel, black where nothing is hit.
inline cv::Mat render(const Room& room, const PinholeCamera& camera,
                      const Transform& T_world_camera) {
  cv::Mat img(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  const Eigen::Vector3d o = T_world_camera.translation();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d d_cam = camera.unproject(u, v, 1.0).normalized();
      const Eigen::Vector3d d = T_world_camera.linear() * d_cam;
      const std::optional<Hit> h = room.cast(o, d);
      if (!h) continue;
      const Rgb c = room.colour_at(*h);
      img.at<cv::Vec3b>(v, u) = cv::Vec3b(c.b, c.g, c.r);
    }
  }
  return img;
}

/// A camera at `position` looking horizontally along the world direction `yaw` (radians
/// about +z): the optical frame (x right, y down, z forward) in the world frame.
inline Transform camera_looking(const Eigen::Vector3d& position, double yaw) {
  Eigen::Matrix3d R;
  const Eigen::Vector3d forward(std::cos(yaw), std::sin(yaw), 0.0);
  const Eigen::Vector3d down(0.0, 0.0, -1.0);
  const Eigen::Vector3d right = down.cross(forward);  // x = y cross z
  R.col(0) = right;
  R.col(1) = down;
  R.col(2) = forward;
  Transform T = Transform::Identity();
  T.linear() = R;
  T.translation() = position;
  return T;
}

}  // namespace patrol::synthetic
