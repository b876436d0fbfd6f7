#include "daemon/patrolctl/patrol_run.hpp"

#include <sys/resource.h>
#include <time.h>

#include <chrono>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <unordered_map>

#include "core/cloud/ply.hpp"
#include "core/detection/evaluation.hpp"
#include "core/detection/model_views.hpp"
#include "core/detection/report.hpp"
#include "core/features/scan_features.hpp"
#include "core/scan/calibration.hpp"
#include "core/scan/colourise.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "storage/evidence_json.hpp"

namespace patrol::cli {
namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

void write_png(const fs::path& path, const cv::Mat& bgr) {
  if (bgr.empty()) return;
  if (!cv::imwrite(path.string(), bgr))
    throw std::runtime_error("cannot write '" + path.string() + "'");
}

void write_json(const fs::path& path, const nlohmann::json& j) {
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw std::runtime_error("cannot write '" + path.string() + "'");
}

// The crops of `regions` as region_N_current.png / region_N_reference.png in `dir`, and
// their file names in the regions' JSON.
void write_crops(const fs::path& dir, const std::vector<ChangeRegion>& regions,
                 nlohmann::json& regions_json) {
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const std::string stem = "region_" + std::to_string(i);
    if (!regions[i].current_crop.empty()) {
      write_png(dir / (stem + "_current.png"), regions[i].current_crop.bgr);
      regions_json[i]["current_crop"]["png"] = stem + "_current.png";
    }
    if (!regions[i].reference_crop.empty()) {
      write_png(dir / (stem + "_reference.png"), regions[i].reference_crop.bgr);
      regions_json[i]["reference_crop"]["png"] = stem + "_reference.png";
    }
  }
}

// The reference images of the tour as views posed in the model frame.
std::vector<ReferenceView> tour_views(const ReferenceModel& model, const DatasetReader& tour) {
  std::unordered_map<std::string, std::size_t> index;
  for (std::size_t k = 0; k < model.size(); ++k) index[model.info(k).id] = k;
  const Calibration& calib = tour.info().calibration;
  std::vector<ReferenceView> views;
  for (std::size_t k = 0; k < tour.size(); ++k) {
    const auto it = index.find(tour.scan_ids()[k]);
    if (it == index.end()) continue;  // not in the model
    const RawScan raw = tour.read(k);
    std::vector<ScanImage> images;
    for (const RawImage& img : raw.images) {
      ScanImage s;
      s.bgr = img.bgr;
      s.camera = calib.camera;
      s.T_robot_camera = T_robot_camera(calib, img.pantilt.pan_deg, img.pantilt.tilt_deg);
      images.push_back(std::move(s));
    }
    for (ReferenceView& v : reference_views(model.info(it->second), images)) {
      views.push_back(std::move(v));
    }
  }
  return views;
}

// Registered poses kept between runs (PatrolRunOptions::registration_cache): per scan
// the registration JSON (with its timings) and the pose in the model frame.
struct PoseCache {
  std::string key;
  nlohmann::json scans = nlohmann::json::object();
  bool changed = false;

  static PoseCache load(const fs::path& file, const std::string& key) {
    PoseCache c{key};
    if (file.empty() || !fs::exists(file)) return c;
    try {
      const nlohmann::json j = nlohmann::json::parse(std::ifstream(file));
      if (j.value("key", std::string()) == key) c.scans = j.at("scans");
    } catch (const nlohmann::json::exception&) {
      // A damaged cache is rebuilt.
    }
    return c;
  }
  void save(const fs::path& file) const {
    if (file.empty() || !changed) return;
    write_json(file, {{"key", key}, {"scans", scans}});
  }
};

}  // namespace

nlohmann::json registration_scan_json(const ReferenceModel& model, const std::string& id,
                                      const ModelRegistration& r,
                                      const std::optional<Transform>& T_world_true) {
  nlohmann::json s = {{"scan", id}};
  s.update(storage::to_json(r.registration));
  s["translation_error_m"] = nullptr;
  s["rotation_error_deg"] = nullptr;
  s["model_translation_error_m"] = nullptr;
  s["model_rotation_error_deg"] = nullptr;
  s["T_model_robot"] = pose_json(r.T_model_robot);
  if (const auto errors = registration_errors(model, r, T_world_true)) {
    s["translation_error_m"] = errors->relative.translation_m;
    s["rotation_error_deg"] = errors->relative.rotation_deg;
    if (errors->in_model) {
      s["model_translation_error_m"] = errors->in_model->translation_m;
      s["model_rotation_error_deg"] = errors->in_model->rotation_deg;
    }
  }
  return s;
}

std::string registration_line(const nlohmann::json& s) {
  const auto num = [&](const char* key) { return s[key].is_number() ? s[key].get<double>() : 0.0; };
  const std::string ref =
      s["reference_scan"].is_string() ? s["reference_scan"].get<std::string>() : "-";
  std::string line =
      format("scan %s -> %s: %s", s["scan"].get<std::string>().c_str(), ref.c_str(),
             s["trusted"].get<bool>() ? "trusted" : "NOT TRUSTED (localisation failed)");
  line += format(" [%s], S %.3f, matches %zu, 3D %zu, inliers %zu, rmse %.4f m, overlap %.2f",
                 s["explanation"].get<std::string>().c_str(), num("similarity"),
                 s["matches"].get<std::size_t>(), s["correspondences"].get<std::size_t>(),
                 s["inliers"].get<std::size_t>(), num("rmse_m"), num("overlap"));
  if (s["translation_error_m"].is_number()) {
    line +=
        format("; error %.3f m %.2f deg", num("translation_error_m"), num("rotation_error_deg"));
    if (s["model_translation_error_m"].is_number()) {
      line += format(" (in the model frame %.3f m %.2f deg)", num("model_translation_error_m"),
                     num("model_rotation_error_deg"));
    }
  }
  return line;
}

nlohmann::json registration_summary_json(const nlohmann::json& scans, double seconds_per_scan,
                                         std::string_view estimator) {
  std::vector<double> terr, rerr;
  std::size_t trusted = 0;
  for (const nlohmann::json& s : scans) {
    if (!s.value("trusted", false)) continue;
    ++trusted;
    if (s["translation_error_m"].is_number()) {
      terr.push_back(s["translation_error_m"].get<double>());
      rerr.push_back(s["rotation_error_deg"].get<double>());
    }
  }
  const ErrorSummary t = summarise_errors(terr);
  const ErrorSummary r = summarise_errors(rerr);
  const auto number = [](const std::optional<double>& x) {
    return x ? nlohmann::json(*x) : nlohmann::json(nullptr);
  };
  return {{"trusted", trusted},
          {"total", scans.size()},
          {"median_translation_error_m", number(t.median)},
          {"median_rotation_error_deg", number(r.median)},
          {"max_translation_error_m", number(t.max)},
          {"max_rotation_error_deg", number(r.max)},
          {"errors_over",
           "trusted scans with true poses; translation_error_m is against the "
           "chosen reference scan's true pose, model_translation_error_m in the "
           "model frame tied to the world at the first reference scan"},
          {"seconds_per_scan", seconds_per_scan},
          {"estimator", estimator}};
}

std::string registration_summary_line(const nlohmann::json& summary) {
  std::string line = format("%zu of %zu trusted", summary["trusted"].get<std::size_t>(),
                            summary["total"].get<std::size_t>());
  if (summary["median_translation_error_m"].is_number()) {
    line +=
        format("; over the trusted with true poses: median %.3f m %.2f deg, worst %.3f m %.2f deg",
               summary["median_translation_error_m"].get<double>(),
               summary["median_rotation_error_deg"].get<double>(),
               summary["max_translation_error_m"].get<double>(),
               summary["max_rotation_error_deg"].get<double>());
  }
  return line + format("; %.2f s per scan (features + registration)",
                       summary["seconds_per_scan"].get<double>());
}

double thread_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

std::size_t peak_memory_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::size_t>(u.ru_maxrss) * 1024;  // Linux: kilobytes
}

PatrolRun run_patrol(const ReferenceModel& model, const DatasetReader& patrol,
                     const DatasetReader* tour, const PatrolRunOptions& options,
                     const fs::path& out, const ScanHook& hook) {
  PatrolRun run;
  fs::create_directories(out / "regions");
  auto t0 = Clock::now();
  std::optional<VisibilityMap> visibility;
  std::optional<SurfaceSamples> surfaces;
  if (options.use_visibility) {
    visibility = build_visibility(model, options.visibility);
    run.visibility_bytes = visibility->serialise().size();
  }
  const double visibility_s = seconds_since(t0);
  t0 = Clock::now();
  if (options.use_visibility && options.detection.pass_interior_margin_m >= 0.0) {
    surfaces = build_surface_samples(model);
  }
  const double surfaces_s = seconds_since(t0);
  t0 = Clock::now();
  std::optional<FreeSpace> free_space;
  if (options.use_visibility && options.use_free_space) {
    free_space = build_free_space(model, options.free_space);
  }
  const double free_space_s = seconds_since(t0);
  t0 = Clock::now();
  std::vector<ReferenceView> views;
  if (tour != nullptr) views = tour_views(model, *tour);
  const double views_s = seconds_since(t0);
  DetectionParams dp = options.detection;
  dp.use_visibility = options.use_visibility;
  const ChangeDetector detector(model.ndt(), visibility ? &*visibility : nullptr, views, dp,
                                surfaces ? &*surfaces : nullptr,
                                free_space ? &*free_space : nullptr);
  print_line(format("visibility map: %zu voxels, %zu bytes, built in %.2f s; %zu reference views",
                    visibility ? visibility->voxel_count() : 0U, run.visibility_bytes, visibility_s,
                    views.size()));
  if (surfaces) {
    print_line(format("reference surface samples: %zu cells of %.2f m, %zu bytes, built in %.2f s",
                      surfaces->cell_count(), surfaces->cell_m(), surfaces->memory_bytes(),
                      surfaces_s));
  }
  if (free_space) {
    print_line(format("reference free space: %zu range images, %zu bytes, built in %.2f s",
                      free_space->scan_count(), free_space->memory_bytes(), free_space_s));
  }

  PoseCache cache = PoseCache::load(options.registration_cache, options.registration_cache_key);
  std::size_t cached = 0;
  Progress progress("detecting", static_cast<int>(patrol.size()));
  std::vector<ScanDetection> kept;  // regions, rays and origin only, for fusion
  double colourise_s = 0.0, features_s = 0.0, register_s = 0.0, detect_s = 0.0, write_s = 0.0;
  double detect_max_s = 0.0;
  // Detection is single-threaded: its thread's CPU time is what it costs, whatever else
  // the machine runs (the wall time swings several-fold on a shared machine).
  double detect_cpu_s = 0.0, detect_cpu_max_s = 0.0;
  for (std::size_t k = 0; k < patrol.size(); ++k) {
    progress.update(static_cast<int>(k), "reading " + patrol.scan_ids()[k]);
    const RawScan raw = patrol.read(k);
    t0 = Clock::now();
    const Scan scan = colourise(raw, patrol.info().calibration, options.colourise);
    const double colourise_s_k = seconds_since(t0);
    colourise_s += colourise_s_k;
    progress.update(static_cast<int>(k), "registering " + raw.id);
    ModelRegistration r;
    const auto hit = cache.scans.find(raw.id);
    const auto cached_pose =
        hit != cache.scans.end()
            ? storage::pose_from_json(hit->value("T_model_robot", nlohmann::json()))
            : std::nullopt;
    if (cached_pose) {
      // A cached pose: only what detection and the report use is restored.
      r.registration.trusted = (*hit)["json"].at("trusted").get<bool>();
      r.registration.explanation = (*hit)["json"].at("explanation").get<std::string>();
      r.T_model_robot = *cached_pose;
      run.registration_scans.push_back((*hit)["json"]);
      const nlohmann::json& sec = run.registration_scans.back()["seconds"];
      features_s += sec.at("features").get<double>();
      register_s += sec.at("register").get<double>();
      ++cached;
    } else {
      t0 = Clock::now();
      const ScanFeatures f = extract_features(scan, model.settings().features);
      const double features_s_k = seconds_since(t0);
      features_s += features_s_k;
      t0 = Clock::now();
      r = register_to_model(f, scan.points, model, options.registration);
      const double register_s_k = seconds_since(t0);
      register_s += register_s_k;
      run.registration_scans.push_back(
          registration_scan_json(model, raw.id, r, scan.T_world_robot_true));
      run.registration_scans.back()["seconds"] = {
          {"colourise", colourise_s_k}, {"features", features_s_k}, {"register", register_s_k}};
      cache.scans[raw.id] = {{"json", run.registration_scans.back()},
                             {"T_model_robot", storage::pose_json(r.T_model_robot)}};
      cache.changed = true;
    }
    const nlohmann::json& sec = run.registration_scans.back()["seconds"];
    print_line(registration_line(run.registration_scans.back()) +
               format(" (%.2f s)", sec["features"].get<double>() + sec["register"].get<double>()));
    if (!r.registration.trusted) {
      // Localisation failed: never change alarms from an untrusted pose.
      print_line(format("scan %s: localisation failed (%s), not detected", raw.id.c_str(),
                        r.registration.explanation.c_str()));
      run.detection_scans.push_back({{"scan", raw.id}, {"detected", false}});
      if (hook) hook(scan, r, nullptr);
      continue;
    }
    ++run.trusted;
    progress.update(static_cast<int>(k), "detecting " + raw.id);
    t0 = Clock::now();
    const double cpu0 = thread_cpu_s();
    ScanDetection d = detector.detect(scan, r.T_model_robot);
    const double s = seconds_since(t0);
    const double cpu = thread_cpu_s() - cpu0;
    detect_s += s;
    detect_max_s = std::max(detect_max_s, s);
    detect_cpu_s += cpu;
    detect_cpu_max_s = std::max(detect_cpu_max_s, cpu);
    t0 = Clock::now();
    nlohmann::json dj = to_json(d);
    dj["detected"] = true;
    dj["seconds"] = s;
    if (options.per_scan_outputs) {
      const fs::path dir = out / "scans" / raw.id;
      fs::create_directories(dir);
      write_ply(dir / "difference.ply", difference_cloud(d));
      write_crops(dir, d.regions, dj["regions"]);
      write_json(dir / "detection.json", dj);
    }
    write_s += seconds_since(t0);
    print_line(
        format("scan %s: %zu regions, %zu appeared / %zu colour / %zu unknown points, "
               "%zu disappeared voxels, white balance %.3f %.3f %.3f, vanished colours %zu points "
               "(%zu of %zu Gaussians), free space %zu of %zu asked (%.2f s)",
               raw.id.c_str(), d.regions.size(),
               d.stats.labels[static_cast<std::size_t>(PointLabel::kAppeared)],
               d.stats.labels[static_cast<std::size_t>(PointLabel::kColour)],
               d.stats.labels[static_cast<std::size_t>(PointLabel::kUnknown)],
               d.disappeared_voxels.size(), static_cast<double>(d.stats.white_balance[0]),
               static_cast<double>(d.stats.white_balance[1]),
               static_cast<double>(d.stats.white_balance[2]), d.stats.vanished_colour_points,
               d.stats.colours_vanished, d.stats.colours_tested, d.stats.free_space_points,
               d.stats.free_space_queries, s));
    if (hook) hook(scan, r, &d);
    run.detection_scans.push_back(std::move(dj));
    // Fusion needs only the regions, the ray ends and the origin.
    d.cloud = PointCloud();
    d.labels = {};
    d.scores = NdtScores();
    d.disappeared_points = PointCloud();
    kept.push_back(std::move(d));
  }
  progress.finish();
  cache.save(options.registration_cache);
  if (cached > 0) {
    print_line(format("%zu of %zu poses from %s (their registration times are the recorded ones)",
                      cached, patrol.size(), options.registration_cache.string().c_str()));
  }

  t0 = Clock::now();
  run.fusion = fuse_detections(kept, options.fusion);
  const double fusion_s = seconds_since(t0);
  std::vector<Eigen::Vector3f> poses;
  poses.reserve(kept.size());
  for (const ScanDetection& d : kept) poses.push_back(d.origin);
  t0 = Clock::now();
  nlohmann::json fused = to_json(run.fusion);
  write_crops(out / "regions", run.fusion.regions, fused["regions"]);
  write_png(out / "map.png", top_down_map(model.ndt(), run.fusion.regions, poses));
  write_s += seconds_since(t0);

  const double n = std::max<double>(1.0, static_cast<double>(patrol.size()));
  const double nt = std::max<double>(1.0, static_cast<double>(run.trusted));
  run.timing = {{"visibility_build_s", visibility_s},
                {"surface_samples_build_s", surfaces_s},
                {"surface_samples_bytes", surfaces ? surfaces->memory_bytes() : 0U},
                {"free_space_build_s", free_space_s},
                {"free_space_bytes", free_space ? free_space->memory_bytes() : 0U},
                {"reference_views_s", views_s},
                {"colourise_s_per_scan", colourise_s / n},
                {"features_s_per_scan", features_s / n},
                {"register_s_per_scan", register_s / n},
                {"detect_s_per_scan", detect_s / nt},
                {"detect_s_max", detect_max_s},
                {"detect_cpu_s_per_scan", detect_cpu_s / nt},
                {"detect_cpu_s_max", detect_cpu_max_s},
                {"fusion_s", fusion_s},
                {"write_s", write_s},
                {"peak_memory_bytes", peak_memory_bytes()},
                {"visibility_bytes", run.visibility_bytes}};
  const nlohmann::json report = {{"scans", run.detection_scans},
                                 {"registration", run.registration_scans},
                                 {"fusion", fused},
                                 {"timing", run.timing}};
  write_json(out / "report.json", report);
  std::size_t alarms = 0;
  for (const ChangeRegion& r : run.fusion.regions) alarms += r.transient ? 0U : 1U;
  print_line(
      format("%zu of %zu scans localised; %zu regions after fusion (%zu transient); "
             "detection %.2f s per scan (worst %.2f s), CPU %.2f s (worst %.2f s); report in %s",
             run.trusted, patrol.size(), run.fusion.regions.size(),
             run.fusion.regions.size() - alarms, detect_s / nt, detect_max_s, detect_cpu_s / nt,
             detect_cpu_max_s, (out / "report.json").string().c_str()));
  return run;
}

}  // namespace patrol::cli
