#include <filesystem>
#include <iostream>

#include "daemon/patrolctl/cli.hpp"
#include "storage/database.hpp"
#include "storage/model_repository.hpp"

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
  std::cout << db.path().string() << ": schema v" << db.schema_version() << ", "
            << std::filesystem::file_size(db.path()) << " bytes, WAL " << db.wal_bytes()
            << " bytes\n";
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

}  // namespace patrol::cli
