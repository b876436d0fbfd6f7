#include "core/scan/colourise.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>
#include <optional>

namespace patrol {
namespace {

constexpr float kNoDepth = std::numeric_limits<float>::infinity();
/// Nearer to the camera's centre than this a return projects nowhere (PinholeCamera's own
/// minimum depth), m.
constexpr double kMinDepth = 1e-3;

double rad(double deg) { return deg * std::numbers::pi / 180.0; }

/// Row-major index of cell (r, c) in a grid `cols` wide (r, c >= 0).
std::size_t cell_index(int r, int c, int cols) {
  return static_cast<std::size_t>(r) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(c);
}

/// Nearest laser depth per cell of one image, already taken over each cell's
/// neighbourhood (see ColouriseParams::zbuffer_radius_cells).
struct ZBuffer {
  int cell = 1;
  int cols = 0;
  int rows = 0;
  std::vector<float> nearest;  ///< rows x cols, metres along the optical axis

  float at(const Eigen::Vector2d& px) const {
    const int c = std::clamp(static_cast<int>((px.x() + 0.5) / cell), 0, cols - 1);
    const int r = std::clamp(static_cast<int>((px.y() + 0.5) / cell), 0, rows - 1);
    return nearest[cell_index(r, c, cols)];
  }
};

/// The laser's shadow as one image sees it (ColouriseParams::laser_shadow). With the
/// laser at l in the camera frame, the space behind a return at depth d_F images to the
/// ray leaving the return's pixel along D = -(fx l_x, fy l_y), and after s pixels along it
/// lies at inverse depth 1 / d_F - s / |D|. Every return's shadow thus loses inverse depth
/// at the same rate along D, so the largest over all returns is a single walk along D per
/// strip of pixels across it: max(own returns, the previous pixel's - rate). A component
/// of l along the optical axis would make the bands point away from the epipole instead,
/// f |l_xy| / l_z pixels off the principal point; it is left out (2 cm of it on the 0.2 m
/// baseline turns a band at the image border by 4 degrees).
struct ShadowBuffer {
  bool along_v = true;  ///< D runs mostly along v (the band is walked row by row), else along u
  int strip_px = 1;     ///< width of a strip across D, pixels
  int strips = 0;
  int length = 0;                ///< pixels along the walked axis; 0: no test
  std::vector<float> inv_depth;  ///< length x strips: largest shadow inverse depth, 1/m

  /// At a pixel inside the image (so that truncation rounds and floors).
  float at(const Eigen::Vector2d& px) const {
    const double a = along_v ? px.y() : px.x();
    const double x = along_v ? px.x() : px.y();
    const int i = std::clamp(static_cast<int>(a + 0.5), 0, length - 1);
    const int s = std::clamp(static_cast<int>(x + 0.5) / strip_px, 0, strips - 1);
    return inv_depth[cell_index(i, s, strips)];
  }
};

/// Walk geometry of a ShadowBuffer: the axis walked, its direction, and per pixel along it
/// the shift across and the loss of inverse depth.
struct ShadowWalk {
  bool along_v = true;
  int dir = 1;         ///< +1: towards growing v (or u)
  double rate = 0.0;   ///< inverse depth lost per pixel along the walked axis, 1/m
  double shift = 0.0;  ///< pixels across per pixel along
};

std::optional<ShadowWalk> shadow_walk(const Eigen::Vector3d& laser_in_camera,
                                      const PinholeCamera& cam) {
  const Eigen::Vector2d D(-cam.fx * laser_in_camera.x(), -cam.fy * laser_in_camera.y());
  // Under a micrometre of baseline across the optical axis there is no parallax to test.
  if (D.norm() < 1e-6 * std::max(cam.fx, cam.fy)) return std::nullopt;
  ShadowWalk w;
  w.along_v = std::abs(D.y()) >= std::abs(D.x());
  const double along = w.along_v ? D.y() : D.x();
  const double across = w.along_v ? D.x() : D.y();
  w.dir = along > 0.0 ? 1 : -1;
  w.rate = 1.0 / std::abs(along);
  w.shift = across / std::abs(along);
  return w;
}

/// Where a point lands in one image.
struct Projection {
  int image = -1;
  Eigen::Vector2d px;
  double depth = 0.0;
  double centre_distance2 = 0.0;  ///< squared pixel distance to the principal point
};

Rgb sample_bilinear(const cv::Mat& bgr, const Eigen::Vector2d& px) {
  assert(bgr.type() == CV_8UC3);
  const double u = std::clamp(px.x(), 0.0, static_cast<double>(bgr.cols - 1));
  const double v = std::clamp(px.y(), 0.0, static_cast<double>(bgr.rows - 1));
  const int u0 = std::min(static_cast<int>(u), bgr.cols - 2 < 0 ? 0 : bgr.cols - 2);
  const int v0 = std::min(static_cast<int>(v), bgr.rows - 2 < 0 ? 0 : bgr.rows - 2);
  const int u1 = std::min(u0 + 1, bgr.cols - 1);
  const int v1 = std::min(v0 + 1, bgr.rows - 1);
  const double wu = u - u0;
  const double wv = v - v0;
  const auto& a = bgr.at<cv::Vec3b>(v0, u0);
  const auto& b = bgr.at<cv::Vec3b>(v0, u1);
  const auto& c = bgr.at<cv::Vec3b>(v1, u0);
  const auto& d = bgr.at<cv::Vec3b>(v1, u1);
  double out[3];
  for (int k = 0; k < 3; ++k) {
    out[k] = (1 - wv) * ((1 - wu) * a[k] + wu * b[k]) + wv * ((1 - wu) * c[k] + wu * d[k]);
  }
  auto to8 = [](double x) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L));
  };
  return Rgb{to8(out[2]), to8(out[1]), to8(out[0])};  // stored BGR
}

/// The laser returns in one image: (u, v, depth) each, of the unbounded image plane;
/// depth <= kMinDepth (u and v unset) for a return behind the camera. `uvz` is reused
/// from image to image.
void project_returns(const std::vector<Eigen::Vector3d>& points_robot,
                     const Transform& T_camera_robot, const PinholeCamera& cam,
                     std::vector<Eigen::Vector3d>& uvz) {
  uvz.resize(points_robot.size());
  for (std::size_t i = 0; i < points_robot.size(); ++i) {
    const Eigen::Vector3d pc = T_camera_robot * points_robot[i];
    uvz[i].z() = pc.z();
    if (pc.z() <= kMinDepth) continue;
    uvz[i].x() = cam.fx * pc.x() / pc.z() + cam.cx;
    uvz[i].y() = cam.fy * pc.y() / pc.z() + cam.cy;
  }
}

/// Deposits the returns at their pixels and walks their shadows along D.
ShadowBuffer build_shadow_buffer(const std::vector<Eigen::Vector3d>& uvz, const ShadowWalk& w,
                                 const PinholeCamera& cam, const ColouriseParams& params) {
  ShadowBuffer b;
  b.along_v = w.along_v;
  b.strip_px = std::max(1, params.zbuffer_cell_px);
  b.length = w.along_v ? cam.height : cam.width;
  const int across_px = w.along_v ? cam.width : cam.height;
  b.strips = (across_px + b.strip_px - 1) / b.strip_px;
  b.inv_depth.assign(static_cast<std::size_t>(b.length) * static_cast<std::size_t>(b.strips), 0.0F);
  const double first = w.dir > 0 ? 0.0 : b.length - 1.0;
  const double half = std::max(0.0, params.shadow_half_width_px);
  const double across_end = across_px - 0.5;
  for (const Eigen::Vector3d& p : uvz) {
    if (p.z() <= kMinDepth) continue;
    double a = w.along_v ? p.y() : p.x();
    double x = w.along_v ? p.x() : p.y();
    double inv = 1.0 / p.z();
    // A return outside the image before the walk's start can still shadow into it: it
    // enters at the first pixel, that far along its band (the loss is linear).
    const double before = (first - a) * w.dir;
    if (before > 0.5) {
      inv -= before * w.rate;
      x += before * w.shift;
      a = first;
    }
    if (inv <= 0.0 || a < -0.5 || a >= b.length - 0.5) continue;
    if (x + half < -0.5 || x - half >= across_end) continue;
    const int i = std::min(static_cast<int>(a + 0.5), b.length - 1);
    const int s0 = static_cast<int>(std::max(0.0, x - half + 0.5)) / b.strip_px;
    const int s1 = std::min(b.strips - 1, static_cast<int>(x + half + 0.5) / b.strip_px);
    for (int s = s0; s <= s1; ++s) {
      float& cell = b.inv_depth[cell_index(i, s, b.strips)];
      cell = std::max(cell, static_cast<float>(inv));
    }
  }
  // Step n moves one pixel along and round(n * shift) - round((n - 1) * shift) pixels
  // across, in whole strips, so each strip follows D without spreading sideways.
  const auto rate = static_cast<float>(w.rate);
  for (int n = 1; n < b.length; ++n) {
    const int i = w.dir > 0 ? n : b.length - 1 - n;
    const int prev = i - w.dir;
    const auto strip_at = [&](int step) {
      return static_cast<int>(std::lround(step * w.shift / b.strip_px));
    };
    const int ds = strip_at(n) - strip_at(n - 1);
    for (int s = std::max(0, ds); s < std::min(b.strips, b.strips + ds); ++s) {
      float& cell = b.inv_depth[cell_index(i, s, b.strips)];
      cell = std::max(cell, b.inv_depth[cell_index(prev, s - ds, b.strips)] - rate);
    }
  }
  return b;
}

ZBuffer build_zbuffer(const std::vector<Eigen::Vector3d>& uvz, const PinholeCamera& cam,
                      const ColouriseParams& params) {
  ZBuffer z;
  z.cell = std::max(1, params.zbuffer_cell_px);
  z.cols = (cam.width + z.cell - 1) / z.cell;
  z.rows = (cam.height + z.cell - 1) / z.cell;
  std::vector<float> own(static_cast<std::size_t>(z.cols * z.rows), kNoDepth);
  for (const Eigen::Vector3d& p : uvz) {
    if (p.z() <= kMinDepth || !cam.contains(p.head<2>())) continue;
    const int c = std::clamp(static_cast<int>((p.x() + 0.5) / z.cell), 0, z.cols - 1);
    const int r = std::clamp(static_cast<int>((p.y() + 0.5) / z.cell), 0, z.rows - 1);
    float& d = own[cell_index(r, c, z.cols)];
    d = std::min(d, static_cast<float>(p.z()));
  }
  // Nearest depth over each cell's neighbourhood: the laser samples the image sparsely,
  // so a foreground surface must shadow the cells between its samples too.
  const int rad_cells = std::max(0, params.zbuffer_radius_cells);
  z.nearest.assign(own.size(), kNoDepth);
  for (int r = 0; r < z.rows; ++r) {
    for (int c = 0; c < z.cols; ++c) {
      float best = kNoDepth;
      for (int dr = -rad_cells; dr <= rad_cells; ++dr) {
        for (int dc = -rad_cells; dc <= rad_cells; ++dc) {
          const int rr = r + dr;
          const int cc = c + dc;
          if (rr < 0 || cc < 0 || rr >= z.rows || cc >= z.cols) continue;
          best = std::min(best, own[cell_index(rr, cc, z.cols)]);
        }
      }
      z.nearest[cell_index(r, c, z.cols)] = best;
    }
  }
  return z;
}

/// Laser returns of all sweeps as points in the robot frame (paper Sec. VI-B: the tilt
/// of each line is the pan-tilt position at the line's time, interpolated).
void laser_points(const RawScan& raw, const Calibration& calib, const ColouriseParams& params,
                  std::vector<Eigen::Vector3d>& points, std::vector<float>& object_ids,
                  bool& has_ground_truth, ColouriseStats& stats) {
  for (const RawSweep& sweep : raw.sweeps) {
    const std::size_t before = points.size();
    for (const LaserLine& line : sweep.lines) {
      assert(line.valid());
      ++stats.lines;
      const auto pt =
          interpolate_pantilt(sweep.pantilt, line.stamp_s, 0.0, params.max_pantilt_gap_s);
      if (!pt) {
        ++stats.lines_without_tilt;
        continue;
      }
      const Transform T_rl = T_robot_laser(calib, pt->pan_deg, pt->tilt_deg);
      if (!line.object_id.empty()) has_ground_truth = true;
      for (std::size_t i = 0; i < line.size(); ++i) {
        if (line.no_return[i] != NoReturn::kNone) continue;
        ++stats.returns;
        const double r = 1e-3 * line.range_mm[i];
        if (r < params.min_range_m) continue;
        const double a = rad(line.angle_deg(i));
        points.push_back(T_rl * Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.0));
        object_ids.push_back(line.object_id.empty() ? -1.0F
                                                    : static_cast<float>(line.object_id[i]));
      }
    }
    stats.points_per_sweep.push_back(points.size() - before);
  }
}

void colour_laser_points(const RawScan& raw, const Calibration& calib,
                         const ColouriseParams& params, const std::vector<Eigen::Vector3d>& points,
                         Scan& scan, ColouriseStats& stats) {
  const PinholeCamera& cam = calib.camera;
  // The laser's origin in the camera frame is fixed by the head's extrinsics; it is the
  // origin of every line's rays when the laser sits on the pan and tilt axes (the default).
  const Eigen::Vector3d laser_in_camera =
      (calib.T_pantilt_camera.inverse() * calib.T_pantilt_laser).translation();
  const std::optional<ShadowWalk> walk =
      params.laser_shadow ? shadow_walk(laser_in_camera, cam) : std::nullopt;
  std::vector<Transform> T_camera_robot;
  std::vector<ZBuffer> zbuffers;
  std::vector<ShadowBuffer> shadows;
  std::vector<Eigen::Vector3d> uvz;
  for (const RawImage& image : raw.images) {
    assert(image.bgr.type() == CV_8UC3 && image.bgr.cols == cam.width &&
           image.bgr.rows == cam.height);
    const Transform T_rc = T_robot_camera(calib, image.pantilt.pan_deg, image.pantilt.tilt_deg);
    scan.images.push_back(ScanImage{image.bgr, cam, T_rc, image.stamp_s, cv::Mat()});
    T_camera_robot.push_back(T_rc.inverse());
    project_returns(points, T_camera_robot.back(), cam, uvz);
    zbuffers.push_back(build_zbuffer(uvz, cam, params));
    shadows.push_back(walk ? build_shadow_buffer(uvz, *walk, cam, params) : ShadowBuffer{});
  }

  PointCloud& cloud = scan.points;
  cloud.colours.assign(points.size(), Rgb{});
  cloud.colour_valid.assign(points.size(), 0);
  std::vector<Projection> candidates;
  const Eigen::Vector2d centre(cam.cx, cam.cy);
  for (std::size_t i = 0; i < points.size(); ++i) {
    candidates.clear();
    for (std::size_t k = 0; k < T_camera_robot.size(); ++k) {
      const Eigen::Vector3d pc = T_camera_robot[k] * points[i];
      if (const auto px = cam.project(pc)) {
        candidates.push_back({static_cast<int>(k), *px, pc.z(), (*px - centre).squaredNorm()});
      }
    }
    if (candidates.empty()) {
      ++stats.outside_images;
      continue;
    }
    // The image whose centre the point projects nearest to has the least lens
    // distortion and vignetting there.
    std::sort(candidates.begin(), candidates.end(), [](const Projection& a, const Projection& b) {
      return a.centre_distance2 < b.centre_distance2;
    });
    bool coloured = false;
    bool shadow_refused = false;
    for (const Projection& c : candidates) {
      const auto k = static_cast<std::size_t>(c.image);
      const auto nearest = static_cast<double>(zbuffers[k].at(c.px));
      const double tolerance =
          params.occlusion_tolerance_m + params.occlusion_tolerance_rel * c.depth;
      bool visible = c.depth <= nearest + tolerance;
      if (visible && shadows[k].length > 0) {
        // Seen through the laser's shadow nearer than the point (beyond the tolerance).
        const auto shadow_inv_depth = static_cast<double>(shadows[k].at(c.px));
        if (shadow_inv_depth * (c.depth - tolerance) > 1.0) {
          visible = false;
          shadow_refused = true;
        }
      }
      if (visible) {
        cloud.colours[i] = sample_bilinear(raw.images[k].bgr, c.px);
        cloud.colour_valid[i] = 1;
        coloured = true;
        break;
      }
      if (!params.try_other_images) break;
    }
    stats.laser_shadow_refused += shadow_refused;
    if (coloured) {
      ++stats.coloured;
    } else {
      ++stats.occluded;
    }
  }
}

void rgbd_points(const RgbdFrame& f, const ColouriseParams& params, Scan& scan,
                 std::vector<float>& object_ids, ColouriseStats& stats) {
  assert(f.bgr.type() == CV_8UC3 && f.depth.type() == CV_16UC1 && f.bgr.size() == f.depth.size());
  cv::Mat depth_m;
  f.depth.convertTo(depth_m, CV_32F, 1.0 / f.depth_units_per_m);
  scan.images.push_back(ScanImage{f.bgr, f.camera, f.T_robot_camera, f.stamp_s, depth_m});
  const int stride = std::max(1, params.rgbd_stride_px);
  PointCloud& cloud = scan.points;
  for (int v = 0; v < depth_m.rows; v += stride) {
    for (int u = 0; u < depth_m.cols; u += stride) {
      const float z = depth_m.at<float>(v, u);
      if (!(z > 0.0F) || static_cast<double>(z) > params.rgbd_max_depth_m) continue;
      ++stats.returns;
      const Eigen::Vector3d p = f.T_robot_camera * f.camera.unproject(u, v, static_cast<double>(z));
      const auto& c = f.bgr.at<cv::Vec3b>(v, u);
      cloud.positions.push_back(p.cast<float>());
      cloud.colours.push_back(Rgb{c[2], c[1], c[0]});
      cloud.colour_valid.push_back(1);
      object_ids.push_back(-1.0F);
      ++stats.coloured;
    }
  }
}

}  // namespace

ColouriseResult colourise_scan(const RawScan& raw, const Calibration& calib,
                               const ColouriseParams& params) {
  ColouriseResult result;
  Scan& scan = result.scan;
  ColouriseStats& stats = result.stats;
  scan.id = raw.id;
  scan.T_odom_robot = raw.T_odom_robot;
  scan.T_world_robot_true = raw.T_world_robot_true;

  std::vector<float> object_ids;
  bool has_ground_truth = false;
  if (!raw.sweeps.empty()) {
    std::vector<Eigen::Vector3d> points;
    laser_points(raw, calib, params, points, object_ids, has_ground_truth, stats);
    scan.points.positions.reserve(points.size());
    for (const auto& p : points) scan.points.positions.push_back(p.cast<float>());
    colour_laser_points(raw, calib, params, points, scan, stats);
    // Rays start at the pan-tilt centre (the laser sits on the tilt axis by default).
    scan.sensor_origin = calib.T_robot_pantilt.translation();
  }
  if (raw.rgbd) {
    rgbd_points(*raw.rgbd, params, scan, object_ids, stats);
    if (raw.sweeps.empty()) scan.sensor_origin = raw.rgbd->T_robot_camera.translation();
  }
  if (has_ground_truth) scan.points.fields.push_back({kObjectIdField, std::move(object_ids)});
  stats.points = scan.points.size();
  assert(scan.points.valid());
  return result;
}

Scan colourise(const RawScan& raw, const Calibration& calib, const ColouriseParams& params) {
  return colourise_scan(raw, calib, params).scan;
}

}  // namespace patrol
