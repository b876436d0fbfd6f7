// browser_fixture: puts into a patrold database what the browser tests need and the API
// has no way to create quickly (an alarm as detection raises it, a built model without a
// tour), through storage with its events.
//   browser_fixture raise-alarm DB X [KIND]          prints the new alarm's id (model 1)
//   browser_fixture model DB NAME POINTS              a built model of a synthetic room of
//                                                     POINTS points in 4 reference scans;
//                                                     prints {"model": id, "build_s": s}
//   browser_fixture region-alarm DB MODEL X Y YAW_DEG TILT_DEG
//                                                     a patrol's detection with one region
//                                                     whose oriented box is turned by YAW
//                                                     about z and TILT about its x, and its
//                                                     alarm; prints {"alarm", "region",
//                                                     "detection", "patrol"}
//   browser_fixture score-alarms SCENE VARIANT < {"T_world_model": pose, "alarms": [...]}
//                                                     the alarms (GET /api/v1/alarms items)
//                                                     against the scene's ground truth
//                                                     (tests/support/alarm_truth.hpp);
//                                                     prints {"alarms": [{id, kind, world,
//                                                     changes}], "changes", "found",
//                                                     "false_alarms"}
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <numbers>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "../support/alarm_truth.hpp"
#include "core/cloud/transform.hpp"
#include "core/detection/report.hpp"
#include "core/model/reference_model.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/visibility/visibility_map.hpp"
#include "hardware/sim/scene.hpp"
#include "storage/alarm_repository.hpp"
#include "storage/database.hpp"
#include "storage/detection_repository.hpp"
#include "storage/evidence_json.hpp"
#include "storage/model_repository.hpp"

namespace {

using patrol::storage::Database;

constexpr double kDegToRad = std::numbers::pi / 180.0;

void ensure_model_1(Database& db) {
  db.write([](SQLite::Database& tx) {
    tx.exec(
        "INSERT OR IGNORE INTO models(id, name, status, created_at, updated_at) "
        "VALUES (1, 'fixture', 'ready', 0, 0)");
  });
}

int raise_alarm(Database& db, double x, const std::string& kind) {
  ensure_model_1(db);
  patrol::storage::Alarm a;
  a.model_id = 1;
  a.kind = kind;
  a.centroid = {x, 1.0, 0.2};
  a.size_m = 0.5;
  a.score = 0.8;
  const auto raised = patrol::storage::AlarmRepository(db).raise(a, 0.3, 1.8e9 + x);
  std::printf("%lld\n", static_cast<long long>(raised.alarm.id));
  return 0;
}

/// A room of 10 m x 8 m x 2.5 m (floor, four walls) with three crates, `n` points spread
/// over the surfaces in proportion to their area, coloured per surface; model frame.
patrol::PointCloud synthetic_room(std::size_t n) {
  struct Face {
    Eigen::Vector3f origin, u, v;  // the face is origin + s u + t v, s, t in [0, 1]
    patrol::Rgb colour;
  };
  std::vector<Face> faces = {
      {{-5, -4, 0}, {10, 0, 0}, {0, 8, 0}, {150, 140, 120}},    // floor
      {{-5, -4, 0}, {10, 0, 0}, {0, 0, 2.5}, {200, 200, 190}},  // walls
      {{-5, 4, 0}, {10, 0, 0}, {0, 0, 2.5}, {200, 200, 190}},   //
      {{-5, -4, 0}, {0, 8, 0}, {0, 0, 2.5}, {190, 200, 200}},   //
      {{5, -4, 0}, {0, 8, 0}, {0, 0, 2.5}, {190, 200, 200}},    //
  };
  // Crates: centre, size, yaw; their four sides and top.
  const struct {
    Eigen::Vector3f centre, size;
    float yaw_deg;
    patrol::Rgb colour;
  } crates[] = {{{2.0F, 1.0F, 0.25F}, {0.6F, 0.4F, 0.5F}, 30.0F, {180, 60, 40}},
                {{-2.0F, -1.5F, 0.4F}, {1.0F, 0.5F, 0.8F}, -15.0F, {40, 90, 180}},
                {{0.5F, 2.5F, 0.3F}, {0.5F, 0.5F, 0.6F}, 0.0F, {60, 160, 60}}};
  for (const auto& c : crates) {
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf(c.yaw_deg * static_cast<float>(kDegToRad), Eigen::Vector3f::UnitZ())
            .toRotationMatrix();
    const Eigen::Vector3f h = 0.5F * c.size;
    const Eigen::Vector3f ex = R.col(0) * c.size.x();
    const Eigen::Vector3f ey = R.col(1) * c.size.y();
    const Eigen::Vector3f ez = Eigen::Vector3f(0, 0, c.size.z());
    const Eigen::Vector3f lo = c.centre - R * h;  // the corner at -h
    faces.push_back({lo, ex, ez, c.colour});
    faces.push_back({lo + ey, ex, ez, c.colour});
    faces.push_back({lo, ey, ez, c.colour});
    faces.push_back({lo + ex, ey, ez, c.colour});
    faces.push_back({lo + ez, ex, ey, c.colour});
  }
  std::vector<double> area;
  double total = 0.0;
  for (const Face& f : faces) {
    area.push_back(static_cast<double>(f.u.cross(f.v).norm()));
    total += area.back();
  }
  patrol::PointCloud cloud;
  cloud.positions.reserve(n);
  cloud.colours.reserve(n);
  cloud.colour_valid.reserve(n);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::normal_distribution<float> noise(0.0F, 0.005F);  // a laser's range noise, metres
  std::size_t made = 0;
  for (std::size_t k = 0; k < faces.size(); ++k) {
    const std::size_t count =
        k + 1 == faces.size() ? n - made
                              : static_cast<std::size_t>(static_cast<double>(n) * area[k] / total);
    const Face& f = faces[k];
    const Eigen::Vector3f normal = f.u.cross(f.v).normalized();
    for (std::size_t i = 0; i < count; ++i) {
      cloud.positions.push_back(f.origin + unit(rng) * f.u + unit(rng) * f.v + noise(rng) * normal);
      cloud.colours.push_back(f.colour);
      cloud.colour_valid.push_back(1);
    }
    made += count;
  }
  return cloud;
}

int make_model(Database& db, const std::string& name, std::size_t n) {
  const auto t0 = std::chrono::steady_clock::now();
  const patrol::PointCloud room = synthetic_room(n);
  patrol::NdtBuildResult built = patrol::build_colour_ndt(room);
  // Four reference scans at stops around the room, each holding a quarter of the points
  // in its own robot frame (the model's cloud is their union, as after a tour).
  const double stops[4][3] = {
      {-2.5, -2.0, 0.0}, {2.5, -2.0, 90.0}, {2.5, 2.0, 180.0}, {-2.5, 2.0, -90.0}};
  std::vector<patrol::ModelScanInfo> info(4);
  std::vector<patrol::ReferenceScan> scans(4);
  std::vector<std::vector<std::size_t>> members(4);
  for (std::size_t i = 0; i < room.size(); ++i) members[i % 4].push_back(i);
  for (std::size_t k = 0; k < 4; ++k) {
    info[k].id = "synthetic-" + std::to_string(k);
    info[k].T_model_robot = patrol::Transform::Identity();
    info[k].T_model_robot.translation() = Eigen::Vector3d(stops[k][0], stops[k][1], 0.0);
    info[k].T_model_robot.linear() =
        Eigen::AngleAxisd(stops[k][2] * kDegToRad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    info[k].T_odom_robot = info[k].T_model_robot;
    info[k].sensor_origin = Eigen::Vector3d(0, 0, 1.2);
    info[k].placement = k == 0 ? patrol::TourPlacement::kFirst : patrol::TourPlacement::kOdometry;
    scans[k].features.scan_id = info[k].id;
    scans[k].points = patrol::transformed(room.select(members[k]), info[k].T_model_robot.inverse());
  }
  patrol::ReferenceModel model({}, std::move(info), std::move(scans), std::move(built.model));
  patrol::storage::ModelRepository models(db);
  const double now = 1.8e9;
  const auto rec = models.create(name, "{}", now);
  const std::vector<std::optional<std::int64_t>> raw(4);
  models.store_model(rec.id, model, patrol::VisibilityMap{}, raw, now);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("{\"model\": %lld, \"points\": %zu, \"gaussians\": %zu, \"build_s\": %.2f}\n",
              static_cast<long long>(rec.id), room.size(), model.ndt().gaussians().size(), s);
  return 0;
}

int region_alarm(Database& db, std::int64_t model_id, double x, double y, double yaw_deg,
                 double tilt_deg) {
  if (model_id == 1) ensure_model_1(db);
  patrol::ChangeRegion r;
  r.kind = patrol::RegionKind::kAppeared;
  r.centroid = Eigen::Vector3f(static_cast<float>(x), static_cast<float>(y), 0.3F);
  r.box.centre = r.centroid;
  r.box.axes = (Eigen::AngleAxisd(yaw_deg * kDegToRad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(tilt_deg * kDegToRad, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix()
                   .cast<float>();
  r.box.half_extents = Eigen::Vector3f(0.45F, 0.25F, 0.3F);
  r.point_count = 900;
  r.mean_score = 0.8F;
  r.max_score = 0.97F;
  r.seen_by = {"fixture"};

  patrol::storage::DetectionRepository detections(db);
  const auto patrol = detections.start_patrol(model_id, 1.8e9);
  patrol::storage::DetectionRecord det;
  det.model_id = model_id;
  det.patrol_id = patrol.id;
  det.registration_json = R"({"fusion": true, "scans": 1})";
  det.created_at = 1.8e9;
  std::vector<patrol::storage::RegionRecord> regions = {
      {0, "appeared", patrol::to_json(r).dump(), {}, {}}};
  det = detections.insert(det, regions);

  patrol::storage::Alarm a;
  a.model_id = model_id;
  a.patrol_id = patrol.id;
  a.region_id = regions[0].id;
  a.kind = "appeared";
  a.centroid = r.centroid.cast<double>();
  a.size_m = 2.0 * static_cast<double>(r.box.half_extents.maxCoeff());
  a.score = static_cast<double>(r.mean_score);
  const auto raised = patrol::storage::AlarmRepository(db).raise(a, 0.3, 1.8e9 + x);
  std::printf("{\"alarm\": %lld, \"region\": %lld, \"detection\": %lld, \"patrol\": %lld}\n",
              static_cast<long long>(raised.alarm.id), static_cast<long long>(regions[0].id),
              static_cast<long long>(det.id), static_cast<long long>(patrol.id));
  return 0;
}

int score_alarms(const char* scene_file, const char* variant) {
  const nlohmann::json in = nlohmann::json::parse(std::cin);
  const auto T_world_model = patrol::storage::pose_from_json(in.at("T_world_model"));
  if (!T_world_model) throw std::runtime_error("T_world_model is not a pose");
  const auto changes =
      patrol::sim::ground_truth_changes(patrol::sim::load_scene(scene_file), variant);
  nlohmann::json out = {{"alarms", nlohmann::json::array()}, {"false_alarms", 0}};
  std::set<std::string> all;
  std::set<std::string> found;
  for (const auto& c : changes) all.insert(c.id);
  for (const auto& a :
       patrol::testing::alarms_at_changes(in.at("alarms"), *T_world_model, changes)) {
    out["alarms"].push_back({{"id", a.id},
                             {"kind", a.kind},
                             {"world", {a.world.x(), a.world.y(), a.world.z()}},
                             {"changes", a.changes}});
    found.insert(a.changes.begin(), a.changes.end());
    if (a.changes.empty()) out["false_alarms"] = out["false_alarms"].get<int>() + 1;
  }
  out["changes"] = all;
  out["found"] = found;
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

int usage() {
  std::fprintf(stderr,
               "usage: browser_fixture raise-alarm DB X [KIND]\n"
               "       browser_fixture model DB NAME POINTS\n"
               "       browser_fixture region-alarm DB MODEL X Y YAW_DEG TILT_DEG\n"
               "       browser_fixture score-alarms SCENE VARIANT < JSON\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage();
  const std::string command = argv[1];
  try {
    if (command == "score-alarms" && argc == 4) return score_alarms(argv[2], argv[3]);
    Database db(argv[2]);
    if (command == "raise-alarm" && argc >= 4) {
      return raise_alarm(db, std::strtod(argv[3], nullptr), argc > 4 ? argv[4] : "appeared");
    }
    if (command == "model" && argc == 5) {
      return make_model(db, argv[3], std::strtoull(argv[4], nullptr, 10));
    }
    if (command == "region-alarm" && argc == 8) {
      return region_alarm(db, std::strtoll(argv[3], nullptr, 10), std::strtod(argv[4], nullptr),
                          std::strtod(argv[5], nullptr), std::strtod(argv[6], nullptr),
                          std::strtod(argv[7], nullptr));
    }
    return usage();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "browser_fixture: %s\n", e.what());
    return 1;
  }
}
