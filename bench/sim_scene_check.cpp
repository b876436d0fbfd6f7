// Checks that a scene supports the paper's experiment: from every pose of the patrol
// route (in the patrol variant, with its lighting) SIFT must find enough features that
// match a nearby reference pose *correctly* (Sec. III-A: ratio 0.6, one-to-one), and
// every reference pose must match its predecessor (the sequential model build of
// Sec. VI-C). Correct means the two keypoints' true world points (from the renderer's
// depth) agree, which the simulator knows and a registration could only hope for.
// Also writes a top-down map with both routes and the ground-truth changes.
//
//   sim_scene_check SCENE [--variant changed] [--scale 0.5] [--radius 3] [--map OUT.png]
//                         [--map-only] [--poses N]
//
// Prints one line per pose and a summary; by hand, not by ctest (minutes per scene).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/registration/matching.hpp"
#include "core/scan/calibration.hpp"
#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/world.hpp"

namespace {

using patrol::sim::World;

/// The pooled SIFT features of one pose's seven images with their true world points.
struct PoseFeatures {
  cv::Mat descriptors;
  std::vector<Eigen::Vector3d> world;  ///< true surface point of each keypoint
  std::vector<int> per_image;          ///< keypoints per image
};

struct Options {
  std::string scene;
  std::string variant = "changed";
  double scale = 0.5;
  double radius_m = 3.0;
  std::string map;
  bool map_only = false;
  int poses = -1;
};

patrol::PinholeCamera scaled(const patrol::PinholeCamera& c, double s) {
  patrol::PinholeCamera out = c;
  out.fx *= s;
  out.fy *= s;
  out.cx = (c.cx + 0.5) * s - 0.5;
  out.cy = (c.cy + 0.5) * s - 0.5;
  out.width = static_cast<int>(std::lround(c.width * s));
  out.height = static_cast<int>(std::lround(c.height * s));
  return out;
}

PoseFeatures features_at(const World& world, const patrol::sim::RoutePose& pose,
                         const patrol::Calibration& calib, const patrol::PinholeCamera& camera,
                         std::uint64_t seed) {
  PoseFeatures out;
  const auto sift = cv::SIFT::create();
  const patrol::Transform T_world_robot = patrol::planar_pose(pose.x, pose.y, pose.yaw);
  int image = 0;
  for (int pan = -90; pan <= 90; pan += 30, ++image) {  // Sec. VI-B: 7 images, tilt -5 deg
    const patrol::Transform T_world_camera = T_world_robot * patrol::T_robot_camera(calib, pan, -5);
    patrol::sim::RenderOptions ro;
    ro.seed = seed * 100 + static_cast<std::uint64_t>(image);
    const patrol::sim::RenderLayers layers = world.render_layers(camera, T_world_camera, ro);
    cv::Mat grey;
    cv::cvtColor(layers.bgr, grey, cv::COLOR_BGR2GRAY);
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    sift->detectAndCompute(grey, cv::noArray(), kps, desc);
    int kept = 0;
    for (std::size_t i = 0; i < kps.size(); ++i) {
      const int u = std::clamp(static_cast<int>(std::lround(kps[i].pt.x)), 0, camera.width - 1);
      const int v = std::clamp(static_cast<int>(std::lround(kps[i].pt.y)), 0, camera.height - 1);
      const float z = layers.depth_m.at<float>(v, u);
      if (z <= 0.0F) continue;
      out.world.push_back(T_world_camera * camera.unproject(static_cast<double>(kps[i].pt.x),
                                                            static_cast<double>(kps[i].pt.y),
                                                            static_cast<double>(z)));
      out.descriptors.push_back(desc.row(static_cast<int>(i)));
      ++kept;
    }
    out.per_image.push_back(kept);
  }
  return out;
}

struct MatchResult {
  std::size_t matches = 0;
  std::size_t correct = 0;
  double similarity = 0.0;
};

MatchResult match(const PoseFeatures& a, const PoseFeatures& b) {
  const auto m = patrol::match_features(a.descriptors, b.descriptors);
  MatchResult r;
  r.matches = m.size();
  for (const auto& fm : m) {
    const Eigen::Vector3d& pa = a.world[static_cast<std::size_t>(fm.query)];
    const Eigen::Vector3d& pb = b.world[static_cast<std::size_t>(fm.train)];
    // 5 cm: several pixels at the scene's ranges, far below what a wrong match lands at.
    if ((pa - pb).norm() < 0.05) ++r.correct;
  }
  r.similarity = patrol::similarity(r.matches, a.world.size(), b.world.size());  // Eq. 1
  return r;
}

/// A top-down view: what a ray straight down from just under the ceiling meets, routes
/// as arrows (reference green, patrol red), change boxes before (blue) and after (orange).
void write_map(const patrol::sim::Scene& scene, const World& reference, const std::string& variant,
               const std::string& file) {
  constexpr double kMetresPerPx = 0.025;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const auto& p : reference.primitives()) {
    const auto b = p.bounds();
    lo = lo.cwiseMin(b.min.head<2>());
    hi = hi.cwiseMax(b.max.head<2>());
  }
  const int w = static_cast<int>((hi.x() - lo.x()) / kMetresPerPx);
  const int h = static_cast<int>((hi.y() - lo.y()) / kMetresPerPx);
  cv::Mat img(h, w, CV_8UC3);
  const double ceiling_z = 2.7;
  // Walls and pillars reach above the rays' start: drawn as cut (dark) where it lies
  // inside them, as on a floor plan.
  std::vector<patrol::sim::Primitive> cut;
  for (const auto& p : reference.primitives()) {
    const auto b = p.bounds();
    if (p.shape != patrol::sim::Shape::quad && b.min.z() < ceiling_z && b.max.z() > ceiling_z) {
      cut.push_back(p);
    }
  }
  const auto inside = [&](const Eigen::Vector3d& o) {
    return std::any_of(cut.begin(), cut.end(), [&](const patrol::sim::Primitive& p) {
      const Eigen::Vector3d l = p.rotation.transpose() * (o - p.centre);
      if (p.shape == patrol::sim::Shape::cylinder) {
        return l.head<2>().norm() < p.half.x() && std::abs(l.z()) < p.half.z();
      }
      return (l.cwiseAbs().array() < p.half.array()).all();
    });
  };
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3d o(lo.x() + (c + 0.5) * kMetresPerPx, hi.y() - (r + 0.5) * kMetresPerPx,
                              ceiling_z);
      if (inside(o)) {
        img.at<cv::Vec3b>(r, c) = cv::Vec3b(30, 30, 30);
        continue;
      }
      const auto hit =
          reference.cast(o, -Eigen::Vector3d::UnitZ(), 10.0, patrol::sim::RayKind::laser);
      cv::Vec3b px(40, 40, 40);
      if (hit) {
        // Higher surfaces brighter, so furniture stands out from the floor.
        // Colours quantised to steps of 16 levels: a small PNG for the docs.
        const double k = 0.55 + 0.45 * std::clamp(hit->point.z() / 2.0, 0.0, 1.0);
        const auto q = [k](std::uint8_t v) {
          return cv::saturate_cast<std::uint8_t>(std::lround(v * k / 16.0) * 16);
        };
        px = cv::Vec3b(q(hit->colour.b), q(hit->colour.g), q(hit->colour.r));
      }
      img.at<cv::Vec3b>(r, c) = px;
    }
  }
  const auto to_px = [&](const Eigen::Vector3d& p) {
    return cv::Point(static_cast<int>((p.x() - lo.x()) / kMetresPerPx),
                     static_cast<int>((hi.y() - p.y()) / kMetresPerPx));
  };
  const auto draw_box = [&](const patrol::sim::OrientedBox& b, const cv::Scalar& colour) {
    std::vector<cv::Point> corners;
    for (const auto& s : {Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, -1), Eigen::Vector2d(1, 1),
                          Eigen::Vector2d(-1, 1)}) {
      const Eigen::Vector3d local(s.x() * b.half_extents.x(), s.y() * b.half_extents.y(), 0.0);
      corners.push_back(to_px(b.centre + b.rotation * local));
    }
    cv::polylines(img, corners, true, colour, 2, cv::LINE_AA);
  };
  for (const auto& change : patrol::sim::ground_truth_changes(scene, variant)) {
    for (const auto& region : change.regions) {
      const cv::Scalar colour = region.role == patrol::sim::RegionRole::old_place
                                    ? cv::Scalar(255, 80, 0)
                                    : cv::Scalar(0, 140, 255);
      draw_box(region.box, colour);
      cv::putText(img, change.id, to_px(region.box.centre) + cv::Point(6, -6),
                  cv::FONT_HERSHEY_SIMPLEX, 0.7, colour, 2, cv::LINE_AA);
    }
  }
  const auto draw_route = [&](const std::vector<patrol::sim::RoutePose>& route,
                              const cv::Scalar& colour) {
    for (std::size_t i = 0; i < route.size(); ++i) {
      const Eigen::Vector3d p(route[i].x, route[i].y, 0.0);
      const Eigen::Vector3d q =
          p + 0.3 * Eigen::Vector3d(std::cos(route[i].yaw), std::sin(route[i].yaw), 0.0);
      cv::circle(img, to_px(p), 5, colour, cv::FILLED, cv::LINE_AA);
      cv::arrowedLine(img, to_px(p), to_px(q), colour, 2, cv::LINE_AA, 0, 0.3);
      cv::putText(img, std::to_string(i), to_px(p) + cv::Point(-8, 18), cv::FONT_HERSHEY_SIMPLEX,
                  0.4, colour, 1, cv::LINE_AA);
    }
  };
  draw_route(scene.route("reference"), cv::Scalar(0, 160, 0));
  draw_route(scene.route("patrol"), cv::Scalar(0, 0, 220));
  cv::imwrite(file, img, {cv::IMWRITE_PNG_COMPRESSION, 9});
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--variant") {
      opt.variant = value();
    } else if (a == "--scale") {
      opt.scale = std::atof(value().c_str());
    } else if (a == "--radius") {
      opt.radius_m = std::atof(value().c_str());
    } else if (a == "--map") {
      opt.map = value();
    } else if (a == "--map-only") {
      opt.map_only = true;
    } else if (a == "--poses") {
      opt.poses = std::atoi(value().c_str());
    } else if (opt.scene.empty()) {
      opt.scene = a;
    } else {
      std::fprintf(stderr, "unexpected argument %s\n", a.c_str());
      return 2;
    }
  }
  if (opt.scene.empty()) {
    std::fprintf(stderr,
                 "usage: sim_scene_check SCENE [--variant changed] [--scale 0.5] [--radius 3] "
                 "[--map OUT.png] [--map-only] [--poses N]\n");
    return 2;
  }
  const auto t0 = std::chrono::steady_clock::now();
  const patrol::sim::Scene scene = patrol::sim::load_scene(opt.scene);
  const World reference = patrol::sim::build_world(scene, "reference");
  const World patrol_world = patrol::sim::build_world(scene, opt.variant);
  if (!opt.map.empty()) write_map(scene, reference, opt.variant, opt.map);
  if (opt.map_only) return 0;
  const patrol::Calibration calib;
  const patrol::PinholeCamera camera = scaled(calib.camera, opt.scale);
  std::printf("scene %s: %zu primitives, images %dx%d\n", opt.scene.c_str(),
              reference.primitive_count(), camera.width, camera.height);

  const auto& ref_route = scene.route("reference");
  const auto& patrol_route = scene.route("patrol");
  const auto limit = [&](std::size_t n) {
    return opt.poses < 0 ? n : std::min(n, static_cast<std::size_t>(opt.poses));
  };
  std::vector<PoseFeatures> refs;
  std::size_t worst_seq = SIZE_MAX;
  for (std::size_t k = 0; k < ref_route.size(); ++k) {
    refs.push_back(features_at(reference, ref_route[k], calib, camera, k));
    const auto& f = refs.back();
    std::printf("reference %2zu: %5zu keypoints (min per image %d)", k, f.world.size(),
                *std::min_element(f.per_image.begin(), f.per_image.end()));
    if (k > 0) {
      const MatchResult r = match(f, refs[k - 1]);
      worst_seq = std::min(worst_seq, r.correct);
      std::printf("  vs %2zu: %4zu matches, %4zu correct, S %.3f", k - 1, r.matches, r.correct,
                  r.similarity);
    }
    std::printf("\n");
    std::fflush(stdout);
  }
  std::size_t worst_patrol = SIZE_MAX;
  int best_is_correct = 0;
  for (std::size_t k = 0; k < limit(patrol_route.size()); ++k) {
    const PoseFeatures f = features_at(patrol_world, patrol_route[k], calib, camera, 1000 + k);
    // The reference pose the similarity filter would pick among the nearby ones, and the
    // one with the most correct matches.
    MatchResult by_s, by_correct;
    std::size_t s_index = 0, c_index = 0;
    for (std::size_t j = 0; j < refs.size(); ++j) {
      const double d =
          std::hypot(ref_route[j].x - patrol_route[k].x, ref_route[j].y - patrol_route[k].y);
      if (d > opt.radius_m) continue;
      const MatchResult r = match(f, refs[j]);
      if (r.similarity > by_s.similarity) {
        by_s = r;
        s_index = j;
      }
      if (r.correct > by_correct.correct) {
        by_correct = r;
        c_index = j;
      }
    }
    worst_patrol = std::min(worst_patrol, by_s.correct);
    best_is_correct += by_s.correct * 2 > by_s.matches ? 1 : 0;
    std::printf(
        "patrol %2zu: %5zu keypoints (min per image %d)  most similar ref %2zu: S %.3f, %4zu "
        "matches, %4zu correct; most correct ref %2zu: %4zu\n",
        k, f.world.size(), *std::min_element(f.per_image.begin(), f.per_image.end()), s_index,
        by_s.similarity, by_s.matches, by_s.correct, c_index, by_correct.correct);
    std::fflush(stdout);
  }
  std::printf(
      "summary: reference-to-previous min correct matches %zu; patrol-to-most-similar min "
      "correct matches %zu; %d/%zu patrol poses with a majority of correct matches; %.0f s\n",
      worst_seq, worst_patrol, best_is_correct, limit(patrol_route.size()),
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return 0;
}
