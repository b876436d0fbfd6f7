#pragma once

// The synthetic lab of the detection tests: a 6 x 5 x 2.8 m room with furniture, a
// partition that hides a niche from every reference pose, a reference tour of four
// poses, and edits for the patrol (an added box, a removed box, a recoloured patch on a
// wall, an object in the niche, a person in one pose only).

#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "core/colour/illumination.hpp"
#include "core/detection/change_detector.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/scan/scan.hpp"
#include "core/visibility/free_space.hpp"
#include "core/visibility/visibility_map.hpp"
#include "tests/support/synthetic_room.hpp"

namespace patrol::detection_test {

using synthetic::Room;
using synthetic::solid;

inline constexpr double kSensorHeight = 1.0;
inline constexpr double kStepDeg = 0.5;  // ~2.6 cm at 3 m
inline constexpr double kNoise = 0.005;  // range noise, m

// Edited places.
inline const Eigen::AlignedBox3d kAddedBox(Eigen::Vector3d(2.3, 3.2, 0.0),
                                           Eigen::Vector3d(2.7, 3.5, 0.5));
inline const Eigen::AlignedBox3d kRemovedBox(Eigen::Vector3d(3.4, 0.8, 0.0),
                                             Eigen::Vector3d(3.8, 1.2, 0.5));
inline const Eigen::AlignedBox3d kNicheThing(Eigen::Vector3d(5.3, 0.4, 0.0),
                                             Eigen::Vector3d(5.6, 0.7, 0.4));
inline const Eigen::AlignedBox3d kPerson(Eigen::Vector3d(2.0, 1.6, 0.0),
                                         Eigen::Vector3d(2.35, 1.9, 1.7));
// A patch on wall x = 6 (y 2.6..3.6, z 1.0..1.8), painted red in the patrol.
inline const Eigen::AlignedBox3d kPatch(Eigen::Vector3d(5.9, 2.6, 1.0),
                                        Eigen::Vector3d(6.1, 3.6, 1.8));

inline Room reference_room() {
  Room r = synthetic::shell({6.0, 5.0, 2.8});
  // A partition from wall y = 0 to y = 2.2 at x = 4.6..4.7, full height: behind it (x >
  // 4.7, y < ~1.2) no reference pose looks.
  r.add("partition", {4.6, 0.0, 0.0}, {4.7, 2.2, 2.8}, solid({120, 160, 120}));
  r.add("cabinet", {0.0, 3.8, 0.0}, {0.6, 5.0, 1.6}, solid({140, 90, 50}));
  r.add("table", {1.0, 0.2, 0.7}, {2.2, 1.0, 0.75}, solid({90, 60, 40}));
  r.add("removed_box", kRemovedBox.min(), kRemovedBox.max(), solid({40, 60, 200}));
  return r;
}

inline Room patrol_room(bool with_person) {
  Room r = reference_room();
  r.remove("removed_box");
  r.add("added_box", kAddedBox.min(), kAddedBox.max(), solid({220, 200, 40}));
  r.add("niche_thing", kNicheThing.min(), kNicheThing.max(), solid({200, 40, 200}));
  if (with_person) r.add("person", kPerson.min(), kPerson.max(), solid({60, 40, 30}));
  // Red patch (other chromaticity than the blue-grey wall).
  synthetic::Solid* wall = r.find("wall_x1");
  const synthetic::Paint old = wall->paint;
  wall->paint = [old](const Eigen::Vector3d& p) {
    if (p.y() >= kPatch.min().y() && p.y() <= kPatch.max().y() && p.z() >= kPatch.min().z() &&
        p.z() <= kPatch.max().z()) {
      return Rgb{200, 50, 50};
    }
    return old(p);
  };
  return r;
}

/// A pose of the robot: planar, sensor kSensorHeight above the floor.
struct Pose {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
  Transform T_model_robot() const { return planar_pose(x, y, yaw); }
  Eigen::Vector3d sensor() const { return {x, y, kSensorHeight}; }
};

inline const std::vector<Pose>& reference_poses() {
  static const std::vector<Pose> poses{
      {1.2, 1.8, 0.0}, {3.0, 3.6, -0.5}, {1.5, 4.0, -1.0}, {3.8, 2.4, 0.3}};
  return poses;
}

/// Patrol poses: A sees into the niche and everything edited, B sees the person's place
/// (without the person) and the rest, C is for the unchanged room.
inline const Pose kPoseA{5.2, 3.0, -2.2};
inline const Pose kPoseB{1.0, 2.6, 0.2};
inline const Pose kPoseC{2.8, 2.2, 1.0};

/// A scan of `room` from `pose`, in the robot frame, with `images` camera views (yaw
/// 0, 90, 180, 270 deg relative to the robot) of `image_width` pixels.
inline Scan make_scan(const Room& room, const Pose& pose, const std::string& id, std::uint32_t seed,
                      int images = 0, int image_width = 160) {
  Scan s;
  s.id = id;
  s.sensor_origin = Eigen::Vector3d(0.0, 0.0, kSensorHeight);
  const PointCloud world = synthetic::scan(room, pose.sensor(), kStepDeg, kNoise, seed);
  const Transform T_robot_model = pose.T_model_robot().inverse();
  s.points = world;
  for (Eigen::Vector3f& p : s.points.positions)
    p = (T_robot_model * p.cast<double>()).cast<float>();
  const PinholeCamera camera =
      PinholeCamera::from_fov(image_width, image_width * 3 / 4, 90.0 * std::numbers::pi / 180.0);
  for (int i = 0; i < images; ++i) {
    const double yaw = i * std::numbers::pi / 2.0;
    ScanImage img;
    img.camera = camera;
    img.T_robot_camera = synthetic::camera_looking({0.0, 0.0, kSensorHeight + 0.2}, yaw);
    img.bgr = synthetic::render(room, camera, pose.T_model_robot() * img.T_robot_camera);
    s.images.push_back(img);
  }
  return s;
}

/// The free space of this scene's sensor: its 0.5 deg steps need a reach of 0.6 deg,
/// and its 5 mm noise (poses exact) a margin of 3 x 5 mm + 5 mm.
inline FreeSpaceParams scene_free_space() {
  FreeSpaceParams p;
  p.min_reach_deg = 0.6;
  p.margin_m = 0.02;
  return p;
}

/// The reference model of reference_room() from reference_poses().
struct Reference {
  ColourNdt ndt;
  VisibilityMap visibility;
  std::vector<ReferenceView> views;
  FreeSpace free_space{scene_free_space()};
};

inline std::shared_ptr<const Reference> build_reference(int image_width = 160) {
  auto ref = std::make_shared<Reference>();
  const Room room = reference_room();
  PointCloud all;
  std::uint32_t seed = 100;
  int index = 0;
  for (const Pose& pose : reference_poses()) {
    const Scan s = make_scan(room, pose, "ref" + std::to_string(index), seed++, 4, image_width);
    PointCloud in_model = s.points;
    for (Eigen::Vector3f& p : in_model.positions) {
      p = (pose.T_model_robot() * p.cast<double>()).cast<float>();
    }
    ref->visibility.insert_scan(pose.sensor().cast<float>(), in_model.positions);
    ref->free_space.insert_scan(pose.sensor().cast<float>(), in_model.positions);
    for (std::size_t i = 0; i < s.images.size(); ++i) {
      ref->views.push_back({s.id, static_cast<int>(i), s.images[i].bgr, s.images[i].camera,
                            pose.T_model_robot() * s.images[i].T_robot_camera});
    }
    in_model.fields.clear();
    all.append(in_model);
    ++index;
  }
  normalise_illumination(all);
  ref->ndt = build_colour_ndt(all).model;
  return ref;
}

/// Indices of the points of `scan` whose ground-truth solid is `name` in `room`.
inline std::vector<std::size_t> points_of(const Scan& scan, const Room& room,
                                          const std::string& name) {
  int id = -1;
  for (const synthetic::Solid& s : room.solids) {
    if (s.name == name) id = s.id;
  }
  std::vector<std::size_t> out;
  const ScalarField* f = scan.points.field("solid");
  for (std::size_t i = 0; i < scan.points.size(); ++i) {
    if (static_cast<int>(f->values[i]) == id) out.push_back(i);
  }
  return out;
}

// Wide enough that the 0.4 m box at 2.7 m spans ~45 pixels (90 degree field of view).
inline constexpr int kImageWidth = 480;

inline const Reference& reference() {
  static const std::shared_ptr<const Reference> ref = build_reference(kImageWidth);
  return *ref;
}

inline ChangeDetector detector(const DetectionParams& p = {}, bool visibility = true) {
  return ChangeDetector(reference().ndt, visibility ? &reference().visibility : nullptr,
                        reference().views, p);
}

/// The patrol scans A (with the person) and B (without) and their detections, computed
/// once per test program.
struct Patrol {
  Room room = patrol_room(true);
  Scan a = make_scan(patrol_room(true), kPoseA, "A", 7, 4, kImageWidth);
  Scan b = make_scan(patrol_room(false), kPoseB, "B", 8, 4, kImageWidth);
  ScanDetection da = detector().detect(a, kPoseA.T_model_robot());
  ScanDetection db = detector().detect(b, kPoseB.T_model_robot());
};

inline const Patrol& patrol() {
  static const Patrol p;
  return p;
}

}  // namespace patrol::detection_test
