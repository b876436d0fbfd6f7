// patrolctl model build / register: the reference model of a tour and the registration
// of a dataset against it without a pose estimate (issue 4, paper Sec. III).

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>

#include "core/model/model_builder.hpp"
#include "core/model/model_serialisation.hpp"
#include "core/scan/colourise.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "hardware/dataset/dataset.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Prints one result line; on a terminal it first clears the progress line it replaces.
void print_line(const std::string& text) {
  if (::isatty(STDOUT_FILENO) != 0) std::printf("\r\033[K");
  std::printf("%s\n", text.c_str());
  std::fflush(stdout);
}

std::string format(const char* fmt, auto... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

std::string_view placement_name(TourPlacement p) {
  switch (p) {
    case TourPlacement::kFirst:
      return "first";
    case TourPlacement::kRegistered:
      return "registered";
    case TourPlacement::kOdometry:
      return "odometry";
  }
  return "unknown";
}

PoseEstimator parse_estimator(const std::string& s) {
  if (s == "ransac") return PoseEstimator::kRansacThenTrimmedSvd;
  if (s == "trimmed-svd") return PoseEstimator::kTrimmedSvd;
  throw UsageError("--estimator: must be ransac or trimmed-svd, got '" + s + "'");
}

std::vector<std::uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError("--model: cannot open '" + path + "'");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Writes `bytes` to `path` through a temporary file, so a crash never leaves half a model.
void write_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write '" + tmp + "'");
  }
  std::filesystem::rename(tmp, path);
}

nlohmann::json pose_json(const Transform& T) {
  const Eigen::Quaterniond q(T.linear());
  return {{"translation_m", {T.translation().x(), T.translation().y(), T.translation().z()}},
          {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

nlohmann::json number_or_null(const std::vector<double>& v, double x) {
  return v.empty() ? nlohmann::json(nullptr) : nlohmann::json(x);
}

}  // namespace

int model_build(const std::vector<std::string>& args) {
  double contrast = FeatureParams{}.contrast_threshold;
  int max_features = FeatureParams{}.max_features_per_scan;
  int max_width = FeatureParams{}.sift_max_width_px;
  po::options_description opt("options");
  opt.add_options()("dataset", po::value<std::string>()->required(), "recorded tour (dataset)")(
      "out", po::value<std::string>()->required(), "model file to write")(
      "json", po::value<std::string>(), "also write the tour's placement and drift as JSON")(
      "sift-contrast", po::value(&contrast),
      "SIFT contrast threshold (default 0.04, Lowe's; small images may want 0.02)")(
      "max-features", po::value(&max_features),
      "keep at most N SIFT keypoints per scan, the strongest of each image (default 7000; 0: all)")(
      "sift-max-width", po::value(&max_width),
      "reduce wider images to this width before SIFT (default 640; 0: never)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl model build --dataset DIR --out MODEL [--json OUT] [--sift-contrast C] "
             "[--max-features N] [--sift-max-width W]")) {
    return 0;
  }
  if (!(contrast > 0.0)) throw UsageError("--sift-contrast: must be positive");
  if (max_features < 0) throw UsageError("--max-features: must not be negative");
  if (max_width < 0) throw UsageError("--sift-max-width: must not be negative");
  const std::string dir = option(vm, "dataset");
  const std::string out = option(vm, "out");
  const std::string json_out = option(vm, "json");
  const DatasetReader reader(dir);
  if (reader.size() == 0) throw UsageError("--dataset: '" + dir + "' holds no scans");

  const auto t_all = Clock::now();
  ModelBuildParams params;
  params.features.contrast_threshold = contrast;
  params.features.max_features_per_scan = max_features;
  params.features.sift_max_width_px = max_width;
  ReferenceModelBuilder builder(params);
  Progress progress("building", static_cast<int>(reader.size()));
  nlohmann::json steps = nlohmann::json::array();
  double features_s = 0.0, register_s = 0.0;
  for (std::size_t k = 0; k < reader.size(); ++k) {
    progress.update(static_cast<int>(k), "reading " + reader.scan_ids()[k]);
    const RawScan raw = reader.read(k);
    const Scan scan = colourise(raw, reader.info().calibration);
    progress.update(static_cast<int>(k), "features of " + raw.id);
    auto t0 = Clock::now();
    ScanFeatures features = extract_features(scan, params.features);
    const double f_s = seconds_since(t0);
    progress.update(static_cast<int>(k), "registering " + raw.id);
    t0 = Clock::now();
    const TourStep step = builder.add(scan, std::move(features));
    const double r_s = seconds_since(t0);
    features_s += f_s;
    register_s += r_s;
    const ModelScanInfo& i = step.info;
    const RegistrationEvidence& e = step.registration.evidence;
    std::string line =
        format("scan %s: %zu keypoints (%zu with 3D), %s", raw.id.c_str(), step.keypoints,
               step.keypoints_with_position, std::string(placement_name(i.placement)).c_str());
    if (i.placement != TourPlacement::kFirst) {
      line += format(
          " [%s] matches %zu inliers %zu rmse %.4f m overlap %.2f, vs odometry %.3f m "
          "%.2f deg",
          step.registration.explanation.c_str(), e.matches, e.inliers, e.inlier_rmse_m, e.overlap,
          i.odometry_disagreement.translation_m, i.odometry_disagreement.rotation_deg);
    }
    line += format(" (%.1f s + %.1f s)", f_s, r_s);
    print_line(line);
    steps.push_back({{"scan", raw.id},
                     {"placement", placement_name(i.placement)},
                     {"keypoints", step.keypoints},
                     {"keypoints_with_position", step.keypoints_with_position},
                     {"trusted", step.registration.trusted},
                     {"reason", to_string(step.registration.reason)},
                     {"explanation", step.registration.explanation},
                     {"matches", e.matches},
                     {"inliers", e.inliers},
                     {"rmse_m", e.inlier_rmse_m},
                     {"overlap", e.overlap},
                     {"odometry_disagreement_m", i.odometry_disagreement.translation_m},
                     {"odometry_disagreement_deg", i.odometry_disagreement.rotation_deg},
                     {"pose", pose_json(i.T_model_robot)}});
  }
  progress.update(static_cast<int>(reader.size()), "building the Colour 3D-NDT");
  auto t0 = Clock::now();
  NdtBuildStats ndt_stats;
  const ReferenceModel model = builder.finish(&ndt_stats);
  const double ndt_s = seconds_since(t0);
  const std::vector<std::uint8_t> bytes = serialise_model(model);
  write_file(out, bytes);

  std::size_t registered = 0;
  for (const auto& i : model.info()) registered += i.placement == TourPlacement::kRegistered;
  print_line(
      format("model of %zu scans (%zu registered to the previous, %zu on odometry): "
             "%zu Gaussians from %zu points in %.1f s; %.1f MB written to %s",
             model.size(), registered, model.size() - registered - 1, ndt_stats.gaussians,
             ndt_stats.input_points, ndt_s, static_cast<double>(bytes.size()) / 1e6, out.c_str()));
  const TourDrift drift = tour_drift(model.info());
  nlohmann::json drift_json = nullptr;
  if (drift.first_to_last) {
    print_line(
        format("drift first -> last scan: %.3f m %.2f deg; worst over the tour: %.3f m "
               "%.2f deg",
               drift.first_to_last->translation_m, drift.first_to_last->rotation_deg,
               drift.worst.translation_m, drift.worst.rotation_deg));
    drift_json = {{"first_to_last_m", drift.first_to_last->translation_m},
                  {"first_to_last_deg", drift.first_to_last->rotation_deg},
                  {"worst_m", drift.worst.translation_m},
                  {"worst_deg", drift.worst.rotation_deg}};
    for (std::size_t k = 0; k < drift.per_scan.size(); ++k) {
      if (!drift.per_scan[k]) continue;
      steps[k]["drift_m"] = drift.per_scan[k]->translation_m;
      steps[k]["drift_deg"] = drift.per_scan[k]->rotation_deg;
    }
  } else {
    print_line("drift: the dataset has no true poses");
  }
  const double n = static_cast<double>(model.size());
  print_line(format("%.1f s in all; per scan %.2f s features, %.2f s registration",
                    seconds_since(t_all), features_s / n, register_s / n));
  if (!json_out.empty()) {
    const nlohmann::json j = {{"scans", steps},
                              {"summary",
                               {{"scans", model.size()},
                                {"registered", registered},
                                {"drift", drift_json},
                                {"gaussians", ndt_stats.gaussians},
                                {"model_bytes", bytes.size()},
                                {"seconds", seconds_since(t_all)}}}};
    std::ofstream(json_out) << j.dump(2) << "\n";
  }
  return 0;
}

int register_scans(const std::vector<std::string>& args) {
  po::options_description opt("options");
  opt.add_options()("model", po::value<std::string>()->required(), "model file (model build)")(
      "dataset", po::value<std::string>()->required(), "dataset of scans to register")(
      "json", po::value<std::string>(), "write the results as JSON")(
      "estimator", po::value<std::string>(),
      "ransac (default: RANSAC, then the trimmed SVD) or trimmed-svd (the paper's alone)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl register --model MODEL --dataset DIR [--json OUT] [--estimator E]")) {
    return 0;
  }
  const std::string model_file = option(vm, "model");
  const std::string dir = option(vm, "dataset");
  const std::string json_out = option(vm, "json");
  RegistrationParams rp;
  rp.estimator = parse_estimator(option(vm, "estimator", "ransac"));

  auto t0 = Clock::now();
  const ReferenceModel model = [&] {
    try {
      return deserialise_model(read_file(model_file));
    } catch (const ModelFormatError& e) {
      throw std::runtime_error(model_file + ": " + e.what());
    }
  }();
  print_line(format("model %s: %zu reference scans, %zu Gaussians, loaded in %.1f s",
                    model_file.c_str(), model.size(), model.ndt().gaussians().size(),
                    seconds_since(t0)));
  const DatasetReader reader(dir);
  if (reader.size() == 0) throw UsageError("--dataset: '" + dir + "' holds no scans");

  Progress progress("registering", static_cast<int>(reader.size()));
  nlohmann::json scans = nlohmann::json::array();
  std::vector<double> terr, rerr, pipeline_s;
  std::size_t trusted = 0;
  for (std::size_t k = 0; k < reader.size(); ++k) {
    progress.update(static_cast<int>(k), "reading " + reader.scan_ids()[k]);
    const RawScan raw = reader.read(k);
    t0 = Clock::now();
    const Scan scan = colourise(raw, reader.info().calibration);
    const double colourise_s = seconds_since(t0);
    progress.update(static_cast<int>(k), "features of " + raw.id);
    t0 = Clock::now();
    const ScanFeatures f = extract_features(scan, model.settings().features);
    const double features_s = seconds_since(t0);
    progress.update(static_cast<int>(k), "registering " + raw.id);
    t0 = Clock::now();
    const ModelRegistration r = register_to_model(f, scan.points, model, rp);
    const double register_s = seconds_since(t0);
    pipeline_s.push_back(features_s + register_s);
    const RegistrationResult& g = r.registration;
    const RegistrationEvidence& e = g.evidence;
    const auto errors = registration_errors(model, r, scan.T_world_robot_true);
    if (g.trusted) {
      ++trusted;
      if (errors) {
        terr.push_back(errors->relative.translation_m);
        rerr.push_back(errors->relative.rotation_deg);
      }
    }
    std::string line =
        format("scan %s -> %s: %s", raw.id.c_str(), g.reference ? g.reference_id.c_str() : "-",
               g.trusted ? "trusted" : "NOT TRUSTED (localisation failed)");
    line += format(" [%s], S %.3f, matches %zu, 3D %zu, inliers %zu, rmse %.4f m, overlap %.2f",
                   g.explanation.c_str(), e.similarity, e.matches, e.correspondences, e.inliers,
                   e.inlier_rmse_m, e.overlap);
    if (errors) {
      line += format("; error %.3f m %.2f deg", errors->relative.translation_m,
                     errors->relative.rotation_deg);
      if (errors->in_model) {
        line += format(" (in the model frame %.3f m %.2f deg)", errors->in_model->translation_m,
                       errors->in_model->rotation_deg);
      }
    }
    line += format(" (%.2f s)", features_s + register_s);
    print_line(line);

    nlohmann::json candidates = nlohmann::json::array();
    for (const ScanCandidate& c : g.candidates) {
      candidates.push_back({{"reference_scan", model.info(c.reference).id},
                            {"votes", c.votes},
                            {"matches", c.matches},
                            {"similarity", c.similarity}});
    }
    nlohmann::json s = {
        {"scan", raw.id},
        {"reference_scan", g.reference ? nlohmann::json(g.reference_id) : nlohmann::json(nullptr)},
        {"trusted", g.trusted},
        {"reason", to_string(g.reason)},
        {"explanation", g.explanation},
        {"similarity", e.similarity},
        {"matches", e.matches},
        {"correspondences", e.correspondences},
        {"inliers", e.inliers},
        {"rmse_m", e.inlier_rmse_m},
        {"overlap", e.overlap},
        {"translation_std_m", e.translation_std_m},
        {"rotation_std_deg", e.rotation_std_deg},
        {"translation_error_m", nullptr},
        {"rotation_error_deg", nullptr},
        {"model_translation_error_m", nullptr},
        {"model_rotation_error_deg", nullptr},
        {"T_ref_current", pose_json(g.T_ref_current)},
        {"T_model_robot", pose_json(r.T_model_robot)},
        {"candidates", candidates},
        {"seconds",
         {{"colourise", colourise_s}, {"features", features_s}, {"register", register_s}}}};
    if (errors) {
      s["translation_error_m"] = errors->relative.translation_m;
      s["rotation_error_deg"] = errors->relative.rotation_deg;
      if (errors->in_model) {
        s["model_translation_error_m"] = errors->in_model->translation_m;
        s["model_rotation_error_deg"] = errors->in_model->rotation_deg;
      }
    }
    scans.push_back(std::move(s));
  }
  progress.update(static_cast<int>(reader.size()), "done");

  const double seconds_per_scan = pipeline_s.empty()
                                      ? 0.0
                                      : std::accumulate(pipeline_s.begin(), pipeline_s.end(), 0.0) /
                                            static_cast<double>(pipeline_s.size());
  const double tmax = terr.empty() ? 0.0 : *std::max_element(terr.begin(), terr.end());
  const double rmax = rerr.empty() ? 0.0 : *std::max_element(rerr.begin(), rerr.end());
  std::string summary = format("%zu of %zu trusted", trusted, reader.size());
  if (!terr.empty()) {
    summary += format(
        "; over the trusted with true poses: median %.3f m %.2f deg, worst %.3f m "
        "%.2f deg",
        median(terr), median(rerr), tmax, rmax);
  }
  summary += format("; %.2f s per scan (features + registration)", seconds_per_scan);
  print_line(summary);
  if (!json_out.empty()) {
    const nlohmann::json j = {
        {"scans", scans},
        {"summary",
         {{"trusted", trusted},
          {"total", reader.size()},
          {"median_translation_error_m", number_or_null(terr, median(terr))},
          {"median_rotation_error_deg", number_or_null(rerr, median(rerr))},
          {"max_translation_error_m", number_or_null(terr, tmax)},
          {"max_rotation_error_deg", number_or_null(rerr, rmax)},
          {"errors_over",
           "trusted scans with true poses; translation_error_m is against the "
           "chosen reference scan's true pose, model_translation_error_m in the "
           "model frame tied to the world at the first reference scan"},
          {"seconds_per_scan", seconds_per_scan},
          {"estimator", option(vm, "estimator", "ransac")}}}};
    std::ofstream out(json_out);
    out << j.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + json_out + "'");
  }
  return 0;
}

}  // namespace patrol::cli
