#include <chrono>
#include <filesystem>
#include <iostream>

#include "daemon/patrolctl/cli.hpp"
#include "storage/database.hpp"
#include "storage/model_repository.hpp"
#include "storage/retention.hpp"

namespace patrol::cli {
namespace po = boost::program_options;
namespace {

// `--db FILE` of an existing database: patrolctl never creates one by accident (a typo
// in the path would otherwise report an empty, healthy database).
std::filesystem::path existing_db(const po::variables_map& vm) {
  std::filesystem::path path = option(vm, "db");
  if (!std::filesystem::exists(path)) throw UsageError("--db: no file '" + path.string() + "'");
  return path;
}

po::options_description db_option() {
  po::options_description opt("options");
  opt.add_options()("db", po::value<std::string>()->required(), "patrold database file");
  return opt;
}

}  // namespace

int db_info(const std::vector<std::string>& args) {
  po::variables_map vm;
  if (!parse(args, db_option(), vm, "patrolctl db info --db FILE")) return 0;
  storage::Database db(existing_db(vm));
  const storage::DatabaseSpace space = storage::database_space(db);
  std::cout << db.path().string() << ": schema v" << db.schema_version() << ", "
            << std::filesystem::file_size(db.path()) << " bytes (" << space.in_use << " of data, "
            << space.free_pages << " free inside), WAL " << db.wal_bytes() << " bytes\n";
  db.read([](SQLite::Database& c) {
    for (const char* table : {"models", "model_tiles", "scans", "patrols", "detections", "regions",
                              "alarms", "events", "webhooks", "outbox", "tokens"}) {
      const std::int64_t rows =
          c.execAndGet(std::string("SELECT count(*) FROM ") + table).getInt64();
      std::cout << "  " << table << ": " << rows << "\n";
    }
  });
  storage::ModelRepository models(db);
  std::optional<std::int64_t> cursor;
  do {
    const auto page = models.list(100, cursor);
    for (const auto& m : page.items) {
      std::cout << "  model " << m.id << " '" << m.name << "': " << storage::to_string(m.status)
                << (m.error ? " (" + *m.error + ")" : "") << "\n";
    }
    cursor = page.next_cursor;
  } while (cursor);
  return 0;
}

int db_check(const std::vector<std::string>& args) {
  po::variables_map vm;
  if (!parse(args, db_option(), vm, "patrolctl db check --db FILE")) return 0;
  storage::Database db(existing_db(vm));
  const std::vector<std::string> problems = db.integrity_problems();
  for (const std::string& p : problems) std::cout << p << "\n";
  std::cout << db.path().string() << ": "
            << (problems.empty() ? "ok" : std::to_string(problems.size()) + " problems") << "\n";
  return problems.empty() ? 0 : 1;
}

int db_backup(const std::vector<std::string>& args) {
  po::options_description opt = db_option();
  opt.add_options()("out", po::value<std::string>()->required(), "backup file to create");
  po::variables_map vm;
  if (!parse(args, opt, vm, "patrolctl db backup --db FILE --out FILE")) return 0;
  storage::Database db(existing_db(vm));
  const std::filesystem::path out = option(vm, "out");
  db.backup_to(out);
  std::cout << "backed up " << db.path().string() << " to " << out.string() << " ("
            << std::filesystem::file_size(out) << " bytes)\n";
  return 0;
}

int db_prune(const std::vector<std::string>& args) {
  const storage::RetentionPolicy defaults;
  po::options_description opt = db_option();
  opt.add_options()("days", po::value<double>()->default_value(defaults.max_age_days),
                    "patrol stops older than this lose raw scan, cloud and crops; older ended jobs "
                    "and delivered events go (0: none)")(
      "max-bytes", po::value<std::int64_t>()->default_value(defaults.max_bytes),
      "the oldest stops go first past this many bytes of data (0: no cap)")(
      "min-free-bytes", po::value<std::int64_t>()->default_value(defaults.min_free_bytes),
      "the same below this much room for the database (0: no floor)");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl db prune --db FILE [--days D] [--max-bytes B] [--min-free-bytes B]")) {
    return 0;
  }
  const storage::RetentionPolicy policy{vm["days"].as<double>(), vm["max-bytes"].as<std::int64_t>(),
                                        vm["min-free-bytes"].as<std::int64_t>()};
  if (!(policy.max_age_days >= 0.0) || policy.max_bytes < 0 || policy.min_free_bytes < 0) {
    throw UsageError("--days, --max-bytes and --min-free-bytes must be >= 0");
  }
  storage::Database db(existing_db(vm));
  const double now =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const storage::PruneReport r = storage::prune(db, policy, now);
  std::cout << db.path().string() << ": " << r.scans_deleted << " raw patrol scans, "
            << r.clouds_dropped << " difference clouds, the crops of " << r.crops_dropped
            << " regions, " << r.events_deleted << " events and " << r.jobs_deleted
            << " jobs let go; " << r.bytes_in_use_after << " bytes of data (was "
            << r.bytes_in_use_before << ")\n";
  if (r.short_of_space) {
    std::cout << "still over the cap or below the floor: what remains is always kept (models, "
                 "alarms, detection records; under the cap alone, the stops of a running patrol)\n";
  }
  return 0;
}

}  // namespace patrol::cli
