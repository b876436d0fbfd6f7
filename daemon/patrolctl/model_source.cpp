#include "daemon/patrolctl/model_source.hpp"

#include <chrono>
#include <filesystem>

#include "core/detection/model_views.hpp"
#include "core/model/model_serialisation.hpp"
#include "core/scan/scan_serialisation.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "storage/model_repository.hpp"
#include "storage/scan_repository.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

double now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

void add_model_source_options(po::options_description& options) {
  options.add_options()("model", po::value<std::string>()->required(),
                        "model file (model build --out), or with --db the model's name")(
      "db", po::value<std::string>(), "patrold database holding the model (model build --db)");
}

ReferenceModel load_model_source(const po::variables_map& vm) {
  const std::string model = option(vm, "model");
  if (vm.count("db") == 0) {
    try {
      return deserialise_model(read_file(model, "--model"));
    } catch (const ModelFormatError& e) {
      throw std::runtime_error(model + ": " + e.what());
    }
  }
  const std::string db_file = option(vm, "db");
  if (!std::filesystem::exists(db_file)) throw UsageError("--db: no file '" + db_file + "'");
  storage::Database db(db_file);
  storage::ModelRepository models(db);
  const std::optional<storage::ModelRecord> record = models.find_by_name(model);
  if (!record) throw UsageError("--model: " + db_file + " holds no model named '" + model + "'");
  if (record->status != storage::ModelStatus::kReady) {
    throw std::runtime_error(db_file + ": model '" + model + "' is " + to_string(record->status) +
                             ", not ready" + (record->error ? ": " + *record->error : ""));
  }
  return models.load_model(record->id);
}

std::int64_t store_model_in_db(const std::string& db_file, const std::string& name,
                               const std::string& params_json, const ReferenceModel& model,
                               const std::vector<Scan>& tour_scans) {
  storage::Database db(db_file);
  storage::ModelRepository models(db);
  storage::ScanRepository scans(db);
  if (models.find_by_name(name)) {
    throw UsageError("--name: " + db_file + " already holds a model named '" + name + "'");
  }
  const storage::ModelRecord record = models.create(name, params_json, now_s());
  std::vector<std::optional<std::int64_t>> raw_ids(model.size());
  for (const Scan& s : tour_scans) {
    std::size_t k = 0;
    while (k < model.size() && model.info(k).id != s.id) ++k;
    if (k == model.size()) continue;  // a scan the model did not keep
    storage::ScanRecord r;
    r.kind = s.images.empty() || s.images[0].depth_m.empty() ? storage::ScanKind::kLaser
                                                             : storage::ScanKind::kRgbd;
    r.created_at = now_s();
    r.odometry_json = pose_json(s.T_odom_robot).dump();
    if (s.T_world_robot_true) r.true_pose_json = pose_json(*s.T_world_robot_true).dump();
    r.raw = serialise_scan(s);
    raw_ids[k] = scans.insert(r);
  }
  models.store_model(record.id, model, build_visibility(model), raw_ids, now_s());
  return record.id;
}

}  // namespace patrol::cli
