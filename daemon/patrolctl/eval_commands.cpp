// patrolctl eval: the whole method on a simulated scene, scored against the simulator's
// ground truth (issue 5, DESIGN.md Sec. 4). It runs the same code paths as the commands
// an operator uses, in order: `sim record` of the tour and of the patrol, `model build`,
// then the patrol run of `patrolctl detect` (registration with no pose estimate,
// detection, fusion); the scoring is core/detection/evaluation.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "core/detection/evaluation.hpp"
#include "core/detection/report.hpp"
#include "core/model/model_serialisation.hpp"
#include "core/scan/colourise.hpp"
#include "core/serialisation/byte_io.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "daemon/patrolctl/patrol_run.hpp"
#include "hardware/dataset/dataset.hpp"
#include "hardware/sim/ground_truth.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol::cli {
namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

TruthRole role_of(sim::RegionRole r) {
  switch (r) {
    case sim::RegionRole::old_place:
      return TruthRole::kOldPlace;
    case sim::RegionRole::new_place:
      return TruthRole::kNewPlace;
    case sim::RegionRole::appearance:
      return TruthRole::kAppearance;
  }
  return TruthRole::kAppearance;
}

// A world-frame box of the simulator in the model frame.
OrientedBox model_box(const sim::OrientedBox& b, const Transform& T_model_world) {
  OrientedBox out;
  out.centre = (T_model_world * b.centre).cast<float>();
  out.axes = (T_model_world.linear() * b.rotation).cast<float>();
  out.half_extents = b.half_extents.cast<float>();
  return out;
}

nlohmann::json box_json(const OrientedBox& b) {
  const Eigen::Vector3f s = b.size();
  return {{"centre", {b.centre.x(), b.centre.y(), b.centre.z()}}, {"size", {s.x(), s.y(), s.z()}}};
}

nlohmann::json number_or_null(const std::optional<double>& x) {
  return x ? nlohmann::json(*x) : nlohmann::json(nullptr);
}

// The ground truth of the point metrics: which objects' points are changed, spatially and
// in colour, and the scores collected over the patrol.
struct PointTruth {
  std::set<int> spatial_objects;  ///< objects whose geometry changed (their new place)
  std::set<int> colour_objects;   ///< objects of colour-only changes
  std::vector<float> spatial_scores, colour_scores;
  std::vector<std::uint8_t> spatial_positive, colour_positive;
  std::vector<int> spatial_object;  ///< the object of each spatial score (-1: none)
  std::size_t points = 0, unknown = 0, unknown_positive = 0, no_object = 0;
  // Labels as detections: kAppeared for space, kColour for colour.
  std::size_t spatial_tp = 0, spatial_fp = 0, spatial_fn = 0;
  std::size_t colour_tp = 0, colour_fp = 0, colour_fn = 0;

  void add(const Scan& scan, const ScanDetection& d) {
    const ScalarField* ids = scan.points.field(kObjectIdField);
    const ScalarField* spatial = d.cloud.field(kSpatialScoreField);
    const ScalarField* colour = d.cloud.field(kColourScoreField);
    if (ids == nullptr || spatial == nullptr || colour == nullptr) return;
    for (std::size_t i = 0; i < d.cloud.size(); ++i) {
      if (d.labels[i] == PointLabel::kInvalid) continue;
      ++points;
      const int id = static_cast<int>(std::lround(ids->values[i]));
      if (id < 0) ++no_object;
      const bool sp = spatial_objects.count(id) != 0;
      const bool cp = colour_objects.count(id) != 0;
      if (d.labels[i] == PointLabel::kUnknown) {
        ++unknown;
        unknown_positive += (sp || cp) ? 1U : 0U;
        continue;
      }
      spatial_scores.push_back(spatial->values[i]);
      spatial_positive.push_back(sp ? 1 : 0);
      spatial_object.push_back(id);
      const bool flagged_space = d.labels[i] == PointLabel::kAppeared;
      spatial_tp += (sp && flagged_space) ? 1U : 0U;
      spatial_fp += (!sp && flagged_space) ? 1U : 0U;
      spatial_fn += (sp && !flagged_space) ? 1U : 0U;
      if (sp) continue;  // a moved object's points are not part of the colour metric
      colour_scores.push_back(colour->values[i]);
      colour_positive.push_back(cp ? 1 : 0);
      const bool flagged_colour = d.labels[i] == PointLabel::kColour;
      colour_tp += (cp && flagged_colour) ? 1U : 0U;
      colour_fp += (!cp && flagged_colour) ? 1U : 0U;
      colour_fn += (cp && !flagged_colour) ? 1U : 0U;
    }
  }
};

// Where the spatial ranking is lost, per object: its points, their mean score, and the
// share of them on the wrong side of 0.5 and 0.1 (a positive below, a negative above).
nlohmann::json spatial_by_object(const PointTruth& p, const sim::Scene& scene) {
  struct Tally {
    std::size_t n = 0, below_half = 0, below_tenth = 0, above_half = 0, above_tenth = 0;
    double sum = 0.0;
    bool positive = false;
  };
  std::map<int, Tally> by;
  for (std::size_t i = 0; i < p.spatial_scores.size(); ++i) {
    Tally& t = by[p.spatial_object[i]];
    const double s = static_cast<double>(p.spatial_scores[i]);
    ++t.n;
    t.sum += s;
    t.positive = p.spatial_positive[i] != 0;
    t.below_half += s < 0.5 ? 1U : 0U;
    t.below_tenth += s < 0.1 ? 1U : 0U;
    t.above_half += s >= 0.5 ? 1U : 0U;
    t.above_tenth += s >= 0.1 ? 1U : 0U;
  }
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [id, t] : by) {
    const double n = static_cast<double>(t.n);
    const auto share = [n](std::size_t k) { return static_cast<double>(k) / n; };
    const std::string name = id >= 0 && static_cast<std::size_t>(id) < scene.object_names.size()
                                 ? scene.object_names[static_cast<std::size_t>(id)]
                                 : std::string("(none)");
    out.push_back({{"object", name},
                   {"id", id},
                   {"positive", t.positive},
                   {"points", t.n},
                   {"mean_score", t.sum / static_cast<double>(t.n)},
                   {"wrong_side_of_0.5", share(t.positive ? t.below_half : t.above_half)},
                   {"wrong_side_of_0.1", share(t.positive ? t.below_tenth : t.above_tenth)}});
  }
  return out;
}

nlohmann::json ranking_json(const RankingScores& r, std::size_t tp, std::size_t fp,
                            std::size_t fn) {
  const auto ratio = [](std::size_t a, std::size_t b) {
    return b == 0 ? nlohmann::json(nullptr)
                  : nlohmann::json(static_cast<double>(a) / static_cast<double>(b));
  };
  return {{"positives", r.positives},
          {"negatives", r.negatives},
          {"auroc", number_or_null(r.auroc)},
          {"ap", number_or_null(r.average_precision)},
          {"label_precision", ratio(tp, tp + fp)},
          {"label_recall", ratio(tp, tp + fn)}};
}

std::string fmt_or_dash(const nlohmann::json& j, const char* fmt, double scale = 1.0) {
  return j.is_number() ? format(fmt, j.get<double>() * scale) : std::string("-");
}

// What the registration of a patrol scan reads of the model (register_to_model): its
// settings and reference scans (features, kept clouds, poses), not the NDT, which only
// detection reads. The pose cache is keyed by these, so that a model rebuilt with another
// NDT (another query support, another split rule) keeps its registered poses; a change of
// anything registration reads changes these bytes and the key.
std::string registration_fingerprint(const ReferenceModel& model) {
  ByteWriter parts;  // the CRC of each part
  parts.u32(crc32(serialise_settings(model.settings())));
  std::size_t size = 0;
  for (std::size_t k = 0; k < model.size(); ++k) {
    const std::vector<std::uint8_t> scan = serialise_model_scan(model.info(k), model.scans()[k]);
    parts.u32(crc32(scan));
    size += scan.size();
  }
  return format("model settings and %zu scans crc %08x size %zu", model.size(), crc32(parts.bytes),
                size);
}

// What a recording's registration depends on: its index's CRC and every file's name and
// size (the images and clouds are too large to hash on every run; a re-recording
// rewrites the index).
std::string recording_fingerprint(const fs::path& dir) {
  const std::vector<std::uint8_t> index = read_file((dir / "dataset.json").string(), "--work");
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) {
      files.push_back(fs::relative(e.path(), dir).string() + ":" + std::to_string(e.file_size()));
    }
  }
  std::sort(files.begin(), files.end());
  std::string all;
  for (const std::string& f : files) all += f + "\n";
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(all.data());
  return format("index crc %08x, %zu files crc %08x", crc32(index), files.size(),
                crc32(std::span<const std::uint8_t>(bytes, all.size())));
}

}  // namespace

int eval_scene(const std::vector<std::string>& args) {
  unsigned long long seed = 1;
  po::options_description opt("options");
  opt.add_options()("scene", po::value<std::string>()->required(), "scene JSON file")(
      "variant", po::value<std::string>(), "the patrol's variant (default: changed)")(
      "json", po::value<std::string>()->required(), "write the evaluation as JSON")(
      "work", po::value<std::string>(),
      "directory for the recorded tours, the model and the detection outputs (default: the "
      "JSON's name + .work); recorded tours found there are reused")(
      "tour-route", po::value<std::string>(), "route of the reference tour (default: reference)")(
      "patrol-route", po::value<std::string>(), "route of the patrol (default: patrol)")(
      "seed", po::value(&seed), "seed of the simulated sensors (default 1)")(
      "reuse-model", "use the model in the work directory if there is one")(
      "reuse-poses",
      "reuse the patrol's registered poses kept in the work directory "
      "(poses-PATROL-ESTIMATOR.json) when the "
      "model, the patrol recording and the estimator are the ones they were registered "
      "with; new ones are added")(
      "no-visibility", "the paper's detection: no unknown space, no disappeared surfaces")(
      "own-cell", "the paper's NDT query: the point's own cell only, no neighbour cells")(
      "no-tolerance", "no registration tolerance around reference surfaces")(
      "no-white-balance", "no per-scan white balance before the colour score")(
      "no-pass-samples",
      "confirm passes through reference surfaces by the NDT Gaussians alone, not the "
      "reference returns")("no-free-space",
                           "no free-space score from the reference rays (FreeSpace)")(
      "no-laser-shadow",
      "colourise by the z-buffer alone (ColouriseParams::laser_shadow off), tour and patrol; "
      "--reuse-model builds the model again when it was colourised otherwise")(
      "free-space-appears",
      "label points the reference saw free as appeared, whatever the registration "
      "tolerance (DetectionParams::free_space_appears)")(
      "free-space-margin", po::value<double>(),
      "metres the reference range must exceed a point's (default: FreeSpaceParams::margin_m)")(
      "free-space-agree", po::value<std::size_t>(),
      "reference scans that must see past a point (default: FreeSpaceParams::min_scans)")(
      "free-space-scans", po::value<std::size_t>(),
      "reference scans asked, nearest the patrol scan first; 0: all (default: "
      "DetectionParams::free_space_scans)")(
      "estimator", po::value<std::string>(),
      "ransac (default: RANSAC, then the trimmed SVD) or trimmed-svd (the paper's alone)")(
      "no-scan-outputs", "write only the fused report and map, no per-scan clouds and crops")(
      "vanished-colours",
      "also the vanished-colour evidence per reference Gaussian (DetectionParams::"
      "vanished_colours, off by default)")(
      "vanished-min-expected", po::value<double>(),
      "expected points below which a Gaussian's colour is not tested (default: "
      "DetectionParams::vanished_min_expected)")(
      "vanished-max-share", po::value<double>(),
      "explained share at or below which a colour is gone (default: "
      "DetectionParams::vanished_max_share)")(
      "min-region-points", po::value<std::size_t>(),
      "members a region of any kind needs (default: DetectionParams::min_region_points)")(
      "spatial-tolerance", po::value<double>(),
      "the NDT query's noise allowance beyond a spatial support, in noise-floor sigmas "
      "(default: the model's NdtQueryParams::spatial_tolerance)")(
      "colour-tolerance", po::value<double>(),
      "the NDT query's noise allowance beyond a colour support, in noise-floor sigmas "
      "(default: the model's NdtQueryParams::colour_tolerance)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl eval --scene FILE [--variant NAME] --json OUT [--work DIR] "
             "[--no-visibility] [--own-cell] [--no-tolerance] [--estimator E] [--reuse-model] "
             "[--reuse-poses] [--no-scan-outputs] [--no-white-balance] [--no-pass-samples] "
             "[--vanished-colours] [--vanished-max-share S] [--vanished-min-expected N] "
             "[--min-region-points N] [--no-free-space] [--free-space-appears] "
             "[--free-space-margin M] [--free-space-agree N] [--free-space-scans N] "
             "[--no-laser-shadow]")) {
    return 0;
  }
  const auto t_all = Clock::now();
  const std::string scene_file = option(vm, "scene");
  if (!fs::exists(scene_file)) throw UsageError("--scene: no file '" + scene_file + "'");
  const sim::Scene scene = sim::load_scene(scene_file);
  const std::string variant = option(vm, "variant", "changed");
  if (!scene.find_variant(variant)) throw UsageError("--variant: scene has no '" + variant + "'");
  const std::string json_out = option(vm, "json");
  const fs::path work =
      option(vm, "work", fs::path(json_out).replace_extension("").string() + ".work");
  fs::create_directories(work);
  const std::string tour_route = option(vm, "tour-route", "reference");
  const std::string patrol_route = option(vm, "patrol-route", "patrol");
  const std::string seed_s = std::to_string(seed);

  // 1. Record both tours (sim record), unless recorded already.
  nlohmann::json timing;
  const auto record = [&](const std::string& var, const std::string& route, const fs::path& dir,
                          const char* key) {
    const auto t0 = Clock::now();
    if (fs::exists(dir / "dataset.json")) {
      print_line("reusing " + dir.string());
      timing[key] = nullptr;
      return;
    }
    sim_record({"--scene", scene_file, "--variant", var, "--route", route, "--out", dir.string(),
                "--seed", seed_s});
    timing[key] = seconds_since(t0);
  };
  const fs::path tour_dir = work / ("tour-reference-" + tour_route + "-seed" + seed_s);
  const fs::path patrol_dir = work / ("patrol-" + variant + "-" + patrol_route + "-seed" + seed_s);
  record("reference", tour_route, tour_dir, "record_tour_s");
  record(variant, patrol_route, patrol_dir, "record_patrol_s");

  // 2. Build the model (model build).
  const fs::path model_file = work / "model.bin";
  const fs::path model_json = work / "model.json";
  const bool laser_shadow = vm.count("no-laser-shadow") == 0;
  // A model whose tour was colourised otherwise (model.json's record; older ones have
  // none) is not the one asked for: its colours and so its NDT differ.
  const auto colourised_as_asked = [&] {
    const nlohmann::json j = nlohmann::json::parse(std::ifstream(model_json), nullptr, false);
    const nlohmann::json::json_pointer recorded("/colourise/laser_shadow");
    return j.contains(recorded) && j[recorded] == laser_shadow;
  };
  bool reuse = vm.count("reuse-model") != 0 && fs::exists(model_file) && fs::exists(model_json);
  if (reuse && !colourised_as_asked()) {
    print_line(model_json.string() + ": the model was not colourised as asked (laser shadow " +
               (laser_shadow ? "on" : "off") + "); building it again");
    reuse = false;
  }
  if (reuse) {
    print_line("reusing " + model_file.string());
    timing["model_build_s"] = nullptr;
  } else {
    const auto t0 = Clock::now();
    std::vector<std::string> build_args = {"--dataset", tour_dir.string(),
                                           "--out",     model_file.string(),
                                           "--json",    model_json.string()};
    if (!laser_shadow) build_args.emplace_back("--no-laser-shadow");
    model_build(build_args);
    timing["model_build_s"] = seconds_since(t0);
  }
  const ReferenceModel model = deserialise_model(read_file(model_file.string(), "--model"));
  const nlohmann::json build = nlohmann::json::parse(std::ifstream(model_json));

  // 3. The ground truth in the model frame, which is tied to the world at the first
  // reference scan.
  if (!model.info(0).T_world_robot_true)
    throw std::runtime_error(tour_dir.string() + ": the tour has no true poses");
  const Transform T_model_world =
      model.info(0).T_model_robot * model.info(0).T_world_robot_true->inverse();
  const std::vector<sim::GroundTruthChange> gt = sim::ground_truth_changes(scene, variant);
  std::vector<TruthChange> truth;
  PointTruth points;
  for (const sim::GroundTruthChange& c : gt) {
    TruthChange t{c.id, c.description, {}};
    for (const sim::GroundTruthRegion& r : c.regions)
      t.regions.push_back({role_of(r.role), model_box(r.box, T_model_world), r.geometric});
    truth.push_back(std::move(t));
    std::set<int>& objects = c.geometric ? points.spatial_objects : points.colour_objects;
    if (c.kind != sim::ChangeKind::removed) objects.insert(c.object_id);
    if (!c.other.empty()) objects.insert(scene.object_id(c.other));
  }

  // 4. The patrol run (patrolctl detect), scoring the points of every detected scan.
  PatrolRunOptions options;
  options.use_visibility = vm.count("no-visibility") == 0;
  options.per_scan_outputs = vm.count("no-scan-outputs") == 0;
  const std::string estimator = option(vm, "estimator", "ransac");
  if (estimator == "trimmed-svd") {
    options.registration.estimator = PoseEstimator::kTrimmedSvd;
  } else if (estimator != "ransac") {
    throw UsageError("--estimator: must be ransac or trimmed-svd, got '" + estimator + "'");
  }
  if (vm.count("own-cell") != 0 || vm.count("spatial-tolerance") != 0 ||
      vm.count("colour-tolerance") != 0) {
    NdtQueryParams q = model.ndt().params().query;
    if (vm.count("own-cell") != 0) q.neighbours = NeighbourCandidates::kOwnCell;
    const auto tolerance = [&](const char* name, double& field) {
      if (vm.count(name) == 0) return;
      field = vm[name].as<double>();
      if (!(field >= 0.0 && field <= 10.0)) {
        throw UsageError(std::string("--") + name + ": must be in 0..10 noise sigmas");
      }
    };
    tolerance("spatial-tolerance", q.spatial_tolerance);
    tolerance("colour-tolerance", q.colour_tolerance);
    options.detection.query = q;
  }
  if (vm.count("no-tolerance") != 0) options.detection.registration_tolerance_m = 0.0;
  if (vm.count("no-white-balance") != 0) options.detection.white_balance = false;
  if (vm.count("no-pass-samples") != 0) options.detection.pass_interior_margin_m = -1.0;
  options.use_free_space = vm.count("no-free-space") == 0;
  options.colourise.laser_shadow = laser_shadow;
  if (vm.count("free-space-appears") != 0) options.detection.free_space_appears = true;
  if (vm.count("free-space-margin") != 0) {
    options.free_space.margin_m = vm["free-space-margin"].as<double>();
  }
  if (vm.count("free-space-agree") != 0) {
    options.free_space.min_scans = vm["free-space-agree"].as<std::size_t>();
  }
  if (vm.count("free-space-scans") != 0) {
    options.detection.free_space_scans = vm["free-space-scans"].as<std::size_t>();
  }
  if (vm.count("vanished-colours") != 0) options.detection.vanished_colours = true;
  if (vm.count("vanished-min-expected") != 0) {
    options.detection.vanished_min_expected = vm["vanished-min-expected"].as<double>();
  }
  if (vm.count("vanished-max-share") != 0) {
    options.detection.vanished_max_share = vm["vanished-max-share"].as<double>();
  }
  if (vm.count("min-region-points") != 0) {
    options.detection.min_region_points = vm["min-region-points"].as<std::size_t>();
  }
  if (vm.count("reuse-poses") != 0) {
    options.registration_cache =
        work / ("poses-" + patrol_dir.filename().string() + "-" + estimator + ".json");
    options.registration_cache_key = registration_fingerprint(model) + "; patrol " +
                                     recording_fingerprint(patrol_dir) + "; estimator " + estimator;
  }
  const DatasetReader tour(tour_dir);
  const DatasetReader patrol(patrol_dir);
  const PatrolRun run =
      run_patrol(model, patrol, &tour, options, work / "detect",
                 [&](const Scan& scan, const ModelRegistration&, const ScanDetection* d) {
                   if (d != nullptr) points.add(scan, *d);
                 });

  // 5. Score.
  const MatchResult match = match_regions(run.fusion.regions, truth);
  const RankingScores spatial = rank_scores(points.spatial_scores, points.spatial_positive);
  const RankingScores colour = rank_scores(points.colour_scores, points.colour_positive);
  double seconds_per_scan = 0.0;
  for (const nlohmann::json& s : run.registration_scans) {
    seconds_per_scan +=
        s["seconds"]["features"].get<double>() + s["seconds"]["register"].get<double>();
  }
  seconds_per_scan /= std::max<double>(1.0, static_cast<double>(run.registration_scans.size()));
  const nlohmann::json reg_summary =
      registration_summary_json(run.registration_scans, seconds_per_scan, estimator);

  nlohmann::json changes = nlohmann::json::array();
  for (std::size_t c = 0; c < truth.size(); ++c) {
    nlohmann::json regions = nlohmann::json::array();
    for (std::size_t g = 0; g < truth[c].regions.size(); ++g) {
      const TruthRegionMatch& tm = match.truth[c].regions[g];
      regions.push_back({{"role", to_string(truth[c].regions[g].role)},
                         {"object", gt[c].regions[g].object},
                         {"geometric", truth[c].regions[g].geometric},
                         {"box", box_json(truth[c].regions[g].box)},
                         {"detected", tm.detected()},
                         {"regions", tm.fitting},
                         {"regions_of_other_kind", tm.other}});
    }
    changes.push_back({{"id", truth[c].id},
                       {"kind", sim::to_string(gt[c].kind)},
                       {"object", gt[c].object},
                       {"description", truth[c].description},
                       {"geometric", gt[c].geometric},
                       {"detected", match.truth[c].detected},
                       {"range_region", match.truth[c].range_region},
                       {"regions", regions}});
  }
  nlohmann::json regions = nlohmann::json::array();
  for (std::size_t i = 0; i < run.fusion.regions.size(); ++i) {
    const ChangeRegion& r = run.fusion.regions[i];
    const ReportedMatch& m = match.reported[i];
    nlohmann::json j = to_json(r);
    j.erase("points");
    j["index"] = i;
    j["match"] = m.transient     ? nlohmann::json("transient")
                 : m.false_alarm ? nlohmann::json("false_alarm")
                                 : nlohmann::json(truth[static_cast<std::size_t>(m.change)].id);
    if (m.change >= 0) {
      j["match_role"] = to_string(truth[static_cast<std::size_t>(m.change)]
                                      .regions[static_cast<std::size_t>(m.region)]
                                      .role);
      j["match_share"] = m.share;
      j["match_fitting"] = m.fitting;
    }
    regions.push_back(std::move(j));
  }

  const TourDrift drift = tour_drift(model.info());
  nlohmann::json drift_json = nullptr;
  if (drift.first_to_last) {
    drift_json = {{"first_to_last_m", drift.first_to_last->translation_m},
                  {"first_to_last_deg", drift.first_to_last->rotation_deg},
                  {"worst_m", drift.worst.translation_m},
                  {"worst_deg", drift.worst.rotation_deg}};
  }
  timing.update(run.timing);
  timing["model_bytes"] = fs::file_size(model_file);
  timing["peak_memory_bytes"] = peak_memory_bytes();
  timing["total_s"] = seconds_since(t_all);

  const MatchSummary& ms = match.summary;
  const nlohmann::json summary = {{"changes_total", ms.changes_total},
                                  {"changes_detected", ms.changes_detected},
                                  {"regions_total", ms.regions_total},
                                  {"regions_detected", ms.regions_detected},
                                  {"reported_regions", ms.reported},
                                  {"alarms", ms.alarms},
                                  {"transient", ms.transient},
                                  {"false_alarms", ms.false_alarms},
                                  {"spatial_auroc", number_or_null(spatial.auroc)},
                                  {"colour_auroc", number_or_null(colour.auroc)},
                                  {"spatial_ap", number_or_null(spatial.average_precision)},
                                  {"colour_ap", number_or_null(colour.average_precision)},
                                  {"points", points.points},
                                  {"unknown_points", points.unknown},
                                  {"unknown_points_on_changed_objects", points.unknown_positive},
                                  {"scans_trusted", reg_summary["trusted"]},
                                  {"scans_total", reg_summary["total"]}};
  const nlohmann::json report = {
      {"scene", scene.name},
      {"variant", variant},
      {"options",
       {{"laser_shadow", options.colourise.laser_shadow},
        {"visibility", options.use_visibility},
        {"neighbour_cells", vm.count("own-cell") == 0},
        {"registration_tolerance_m", options.detection.registration_tolerance_m},
        {"white_balance", options.detection.white_balance},
        {"pass_interior_margin_m", options.detection.pass_interior_margin_m},
        {"free_space", options.use_visibility && options.use_free_space},
        {"free_space_appears", options.detection.free_space_appears},
        {"free_space_margin_m", options.free_space.margin_m},
        {"free_space_min_scans", options.free_space.min_scans},
        {"free_space_scans", options.detection.free_space_scans},
        {"vanished_colours", options.detection.vanished_colours},
        {"vanished_max_share", options.detection.vanished_max_share},
        {"vanished_min_expected", options.detection.vanished_min_expected},
        {"min_region_points", options.detection.min_region_points},
        {"spatial_tolerance",
         options.detection.query.value_or(model.ndt().params().query).spatial_tolerance},
        {"colour_tolerance",
         options.detection.query.value_or(model.ndt().params().query).colour_tolerance},
        {"estimator", estimator},
        {"seed", seed}}},
      {"rules",
       {{"region_match",
         "an alarm (region not transient) detects a ground-truth region when at "
         "least min_share of its member points lie in the region's box grown by "
         "margin_m and its kind fits the role (appeared: new place; "
         "disappeared: old place; colour: any); a change is detected when any "
         "of its regions is; an alarm overlapping no ground-truth region is a "
         "false alarm"},
        {"margin_m", TruthMatchParams{}.margin_m},
        {"min_share", TruthMatchParams{}.min_share},
        {"points",
         "spatial: positives are the points on objects whose geometry changed, "
         "negatives all others; colour: positives the points on objects of "
         "colour-only changes, negatives the points on unchanged objects; points "
         "labelled unknown are excluded from both (counted in unknown_points); "
         "label precision/recall take 'appeared' and 'colour' labels as "
         "detections"}}},
      {"registration", {{"scans", run.registration_scans}, {"summary", reg_summary}}},
      {"model",
       {{"scans", model.size()},
        {"registered", build["summary"]["registered"]},
        {"gaussians", model.ndt().gaussians().size()},
        {"bytes", fs::file_size(model_file)},
        {"drift", drift_json},
        {"build", build["scans"]}}},
      {"changes", changes},
      {"regions", regions},
      {"points",
       {{"spatial", ranking_json(spatial, points.spatial_tp, points.spatial_fp, points.spatial_fn)},
        {"spatial_by_object", spatial_by_object(points, scene)},
        {"colour", ranking_json(colour, points.colour_tp, points.colour_fp, points.colour_fn)}}},
      {"summary", summary},
      {"timing", timing}};
  {
    std::ofstream out(json_out);
    out << report.dump(2) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + json_out + "'");
  }

  // The table.
  print_line("");
  print_line("registration: " + registration_summary_line(reg_summary));
  if (drift.first_to_last) {
    print_line(
        format("model drift first -> last: %.3f m %.2f deg (worst over the tour %.3f m "
               "%.2f deg)",
               drift.first_to_last->translation_m, drift.first_to_last->rotation_deg,
               drift.worst.translation_m, drift.worst.rotation_deg));
  }
  print_line(format("%-4s %-10s %-8s %-9s %s", "id", "kind", "detected", "range", "regions"));
  for (const nlohmann::json& c : changes) {
    std::string rs;
    for (const nlohmann::json& r : c["regions"]) {
      rs += format("%s%s:%s", rs.empty() ? "" : ", ", r["role"].get<std::string>().c_str(),
                   r["detected"].get<bool>() ? "yes" : "NO");
      if (!r["regions"].empty()) rs += r["regions"].dump();
      if (!r["regions_of_other_kind"].empty()) rs += " other " + r["regions_of_other_kind"].dump();
    }
    print_line(format("%-4s %-10s %-8s %-9s %s", c["id"].get<std::string>().c_str(),
                      c["kind"].get<std::string>().c_str(),
                      c["detected"].get<bool>() ? "yes" : "NO",
                      c["range_region"].get<bool>() ? "yes" : "no", rs.c_str()));
  }
  for (const nlohmann::json& r : regions) {
    const auto& centroid = r["centroid"];
    print_line(format("region %2zu %-11s at (%.2f, %.2f, %.2f), %5zu points, seen by %zu: %s",
                      r["index"].get<std::size_t>(), r["kind"].get<std::string>().c_str(),
                      centroid[0].get<double>(), centroid[1].get<double>(),
                      centroid[2].get<double>(), r["point_count"].get<std::size_t>(),
                      r["seen_by"].size(), r["match"].get<std::string>().c_str()));
  }
  print_line(
      format("changes %zu/%zu, ground-truth regions %zu/%zu, false alarms %zu "
             "(%zu alarms, %zu transient)",
             ms.changes_detected, ms.changes_total, ms.regions_detected, ms.regions_total,
             ms.false_alarms, ms.alarms, ms.transient));
  print_line(
      format("points: spatial AUROC %s AP %s, colour AUROC %s AP %s; %zu of %zu points "
             "unknown (%zu on changed objects)",
             fmt_or_dash(summary["spatial_auroc"], "%.4f").c_str(),
             fmt_or_dash(summary["spatial_ap"], "%.4f").c_str(),
             fmt_or_dash(summary["colour_auroc"], "%.4f").c_str(),
             fmt_or_dash(summary["colour_ap"], "%.4f").c_str(), points.unknown, points.points,
             points.unknown_positive));
  print_line(format(
      "timing: per scan %.2f s colourise, %.2f s features, %.2f s registration, "
      "%.2f s detection (worst %.2f s; CPU %.2f s, worst %.2f s); fusion %.2f s; "
      "peak memory %.0f MB; "
      "model %.1f MB; total %.0f s",
      timing["colourise_s_per_scan"].get<double>(), timing["features_s_per_scan"].get<double>(),
      timing["register_s_per_scan"].get<double>(), timing["detect_s_per_scan"].get<double>(),
      timing["detect_s_max"].get<double>(), timing["detect_cpu_s_per_scan"].get<double>(),
      timing["detect_cpu_s_max"].get<double>(), timing["fusion_s"].get<double>(),
      static_cast<double>(timing["peak_memory_bytes"].get<std::size_t>()) / 1e6,
      static_cast<double>(timing["model_bytes"].get<std::size_t>()) / 1e6,
      timing["total_s"].get<double>()));
  print_line("wrote " + json_out + "; detection outputs in " + (work / "detect").string());
  return 0;
}

}  // namespace patrol::cli
