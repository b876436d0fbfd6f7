#include "core/scan/colourise.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/core.hpp>

namespace patrol {
namespace {

constexpr float kNoDepth = std::numeric_limits<float>::infinity();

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

ZBuffer build_zbuffer(const std::vector<Eigen::Vector3d>& points_robot,
                      const Transform& T_camera_robot, const PinholeCamera& cam,
                      const ColouriseParams& params) {
  ZBuffer z;
  z.cell = std::max(1, params.zbuffer_cell_px);
  z.cols = (cam.width + z.cell - 1) / z.cell;
  z.rows = (cam.height + z.cell - 1) / z.cell;
  std::vector<float> own(static_cast<std::size_t>(z.cols * z.rows), kNoDepth);
  for (const auto& p : points_robot) {
    const Eigen::Vector3d pc = T_camera_robot * p;
    const auto px = cam.project(pc);
    if (!px) continue;
    const int c = std::clamp(static_cast<int>((px->x() + 0.5) / z.cell), 0, z.cols - 1);
    const int r = std::clamp(static_cast<int>((px->y() + 0.5) / z.cell), 0, z.rows - 1);
    float& d = own[cell_index(r, c, z.cols)];
    d = std::min(d, static_cast<float>(pc.z()));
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
  std::vector<Transform> T_camera_robot;
  std::vector<ZBuffer> zbuffers;
  for (const RawImage& image : raw.images) {
    assert(image.bgr.type() == CV_8UC3 && image.bgr.cols == cam.width &&
           image.bgr.rows == cam.height);
    const Transform T_rc = T_robot_camera(calib, image.pantilt.pan_deg, image.pantilt.tilt_deg);
    scan.images.push_back(ScanImage{image.bgr, cam, T_rc, image.stamp_s, cv::Mat()});
    T_camera_robot.push_back(T_rc.inverse());
    zbuffers.push_back(build_zbuffer(points, T_camera_robot.back(), cam, params));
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
    for (const Projection& c : candidates) {
      const auto nearest =
          static_cast<double>(zbuffers[static_cast<std::size_t>(c.image)].at(c.px));
      const double tolerance =
          params.occlusion_tolerance_m + params.occlusion_tolerance_rel * c.depth;
      if (c.depth <= nearest + tolerance) {
        cloud.colours[i] = sample_bilinear(raw.images[static_cast<std::size_t>(c.image)].bgr, c.px);
        cloud.colour_valid[i] = 1;
        coloured = true;
        break;
      }
      if (!params.try_other_images) break;
    }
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
