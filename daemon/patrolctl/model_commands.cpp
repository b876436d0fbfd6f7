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
#include "daemon/patrolctl/model_source.hpp"
#include "daemon/patrolctl/patrol_run.hpp"
#include "hardware/dataset/dataset.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

using Clock = std::chrono::steady_clock;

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

}  // namespace

int model_build(const std::vector<std::string>& args) {
  double contrast = FeatureParams{}.contrast_threshold;
  int max_features = FeatureParams{}.max_features_per_scan;
  int max_width = FeatureParams{}.sift_max_width_px;
  po::options_description opt("options");
  opt.add_options()("dataset", po::value<std::string>()->required(), "recorded tour (dataset)")(
      "out", po::value<std::string>(), "model file to write")(
      "db", po::value<std::string>(), "store the model in this patrold database (with --name)")(
      "name", po::value<std::string>(), "the model's name in --db")(
      "json", po::value<std::string>(), "also write the tour's placement and drift as JSON")(
      "sift-contrast", po::value(&contrast),
      "SIFT contrast threshold (default 0.04, Lowe's; small images may want 0.02)")(
      "max-features", po::value(&max_features),
      "keep at most N SIFT keypoints per scan, the strongest of each image (default 7000; 0: all)")(
      "sift-max-width", po::value(&max_width),
      "reduce wider images to this width before SIFT (default 640; 0: never)")(
      "no-laser-shadow", "colourise by the z-buffer alone (ColouriseParams::laser_shadow off)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl model build --dataset DIR (--out MODEL | --db FILE --name NAME) "
             "[--json OUT] [--sift-contrast C] [--max-features N] [--sift-max-width W] "
             "[--no-laser-shadow]")) {
    return 0;
  }
  if (!(contrast > 0.0)) throw UsageError("--sift-contrast: must be positive");
  if (max_features < 0) throw UsageError("--max-features: must not be negative");
  if (max_width < 0) throw UsageError("--sift-max-width: must not be negative");
  const std::string dir = option(vm, "dataset");
  const std::string out = option(vm, "out");
  const std::string db_file = option(vm, "db");
  const std::string name = option(vm, "name");
  if (out.empty() && db_file.empty()) throw UsageError("give --out FILE or --db FILE --name NAME");
  if (db_file.empty() != name.empty()) throw UsageError("--db and --name go together");
  const std::string json_out = option(vm, "json");
  const DatasetReader reader(dir);
  if (reader.size() == 0) throw UsageError("--dataset: '" + dir + "' holds no scans");

  const auto t_all = Clock::now();
  ModelBuildParams params;
  params.features.contrast_threshold = contrast;
  params.features.max_features_per_scan = max_features;
  params.features.sift_max_width_px = max_width;
  ColouriseParams colourise_params;
  colourise_params.laser_shadow = vm.count("no-laser-shadow") == 0;
  ReferenceModelBuilder builder(params);
  Progress progress("building", static_cast<int>(reader.size()));
  nlohmann::json steps = nlohmann::json::array();
  double features_s = 0.0, register_s = 0.0;
  std::vector<Scan> tour_scans;  // kept only for --db: their images are reference views
  for (std::size_t k = 0; k < reader.size(); ++k) {
    progress.update(static_cast<int>(k), "reading " + reader.scan_ids()[k]);
    const RawScan raw = reader.read(k);
    Scan scan = colourise(raw, reader.info().calibration, colourise_params);
    progress.update(static_cast<int>(k), "features of " + raw.id);
    auto t0 = Clock::now();
    ScanFeatures features = extract_features(scan, params.features);
    const double f_s = seconds_since(t0);
    progress.update(static_cast<int>(k), "registering " + raw.id);
    t0 = Clock::now();
    const TourStep step = builder.add(scan, std::move(features));
    const double r_s = seconds_since(t0);
    if (!db_file.empty()) tour_scans.push_back(std::move(scan));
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
  if (!out.empty()) write_file(out, bytes);
  if (!db_file.empty()) {
    t0 = Clock::now();
    const nlohmann::json params_json = {{"sift_contrast", contrast},
                                        {"max_features", max_features},
                                        {"sift_max_width", max_width},
                                        {"dataset", dir}};
    const std::int64_t id = store_model_in_db(db_file, name, params_json.dump(), model, tour_scans);
    print_line(format("stored as model %lld '%s' in %s with its %zu tour scans in %.1f s",
                      static_cast<long long>(id), name.c_str(), db_file.c_str(), tour_scans.size(),
                      seconds_since(t0)));
  }

  std::size_t registered = 0;
  for (const auto& i : model.info()) registered += i.placement == TourPlacement::kRegistered;
  print_line(
      format("model of %zu scans (%zu registered to the previous, %zu on odometry): "
             "%zu Gaussians from %zu points in %.1f s; %.1f MB as a model file%s",
             model.size(), registered, model.size() - registered - 1, ndt_stats.gaussians,
             ndt_stats.input_points, ndt_s, static_cast<double>(bytes.size()) / 1e6,
             out.empty() ? "" : (" written to " + out).c_str()));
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
                              {"colourise", {{"laser_shadow", colourise_params.laser_shadow}}},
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
  add_model_source_options(opt);
  opt.add_options()("dataset", po::value<std::string>()->required(),
                    "dataset of scans to register")("json", po::value<std::string>(),
                                                    "write the results as JSON")(
      "estimator", po::value<std::string>(),
      "ransac (default: RANSAC, then the trimmed SVD) or trimmed-svd (the paper's alone)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl register (--model FILE | --db FILE --model NAME) --dataset DIR "
             "[--json OUT] [--estimator E]")) {
    return 0;
  }
  const std::string model_file = option(vm, "model");
  const std::string dir = option(vm, "dataset");
  const std::string json_out = option(vm, "json");
  RegistrationParams rp;
  rp.estimator = parse_estimator(option(vm, "estimator", "ransac"));

  auto t0 = Clock::now();
  const ReferenceModel model = load_model_source(vm);
  print_line(format("model %s: %zu reference scans, %zu Gaussians, loaded in %.1f s",
                    model_file.c_str(), model.size(), model.ndt().gaussians().size(),
                    seconds_since(t0)));
  const DatasetReader reader(dir);
  if (reader.size() == 0) throw UsageError("--dataset: '" + dir + "' holds no scans");

  Progress progress("registering", static_cast<int>(reader.size()));
  nlohmann::json scans = nlohmann::json::array();
  std::vector<double> pipeline_s;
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
    nlohmann::json s = registration_scan_json(model, raw.id, r, scan.T_world_robot_true);
    print_line(registration_line(s) + format(" (%.2f s)", features_s + register_s));
    nlohmann::json candidates = nlohmann::json::array();
    for (const ScanCandidate& c : g.candidates) {
      candidates.push_back({{"reference_scan", model.info(c.reference).id},
                            {"votes", c.votes},
                            {"matches", c.matches},
                            {"similarity", c.similarity}});
    }
    s["candidates"] = candidates;
    s["seconds"] = {{"colourise", colourise_s}, {"features", features_s}, {"register", register_s}};
    scans.push_back(std::move(s));
  }
  progress.update(static_cast<int>(reader.size()), "done");

  const double seconds_per_scan = pipeline_s.empty()
                                      ? 0.0
                                      : std::accumulate(pipeline_s.begin(), pipeline_s.end(), 0.0) /
                                            static_cast<double>(pipeline_s.size());
  const nlohmann::json summary =
      registration_summary_json(scans, seconds_per_scan, option(vm, "estimator", "ransac"));
  print_line(registration_summary_line(summary));
  if (!json_out.empty()) {
    const nlohmann::json j = {{"scans", scans}, {"summary", summary}};
    std::ofstream out(json_out);
    out << j.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + json_out + "'");
  }
  return 0;
}

}  // namespace patrol::cli
