// patrolctl token create/list/revoke: API tokens in the daemon's database.
#include <chrono>
#include <cstdlib>
#include <iomanip>
#include <iostream>

#include "api/auth.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "storage/database.hpp"
#include "storage/token_repository.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

/// The database the daemon uses: --db, else <--state-dir or $STATE_DIRECTORY or ./var>/patrol.db.
std::filesystem::path database_file(const po::variables_map& vm) {
  if (vm.count("db")) return option(vm, "db");
  std::string dir = option(vm, "state-dir");
  if (dir.empty()) {
    const char* state = std::getenv("STATE_DIRECTORY");
    dir = state != nullptr && *state != '\0'
              ? std::string(state).substr(0, std::string(state).find(':'))
              : "var";
  }
  return std::filesystem::path(dir) / "patrol.db";
}

void add_database_options(po::options_description& options) {
  options.add_options()("db", po::value<std::string>(),
                        "database file (default <state-dir>/patrol.db)")(
      "state-dir", po::value<std::string>(),
      "the daemon's state directory (default ./var or $STATE_DIRECTORY)");
}

/// Who did it, for the audit log: the Unix user running patrolctl.
std::string actor() {
  const char* user = std::getenv("USER");
  return std::string("patrolctl:") + (user != nullptr ? user : "unknown");
}

}  // namespace

int token_create(const std::vector<std::string>& args) {
  po::options_description options("patrolctl token create");
  options.add_options()("role", po::value<std::string>()->required(), "viewer, operator or admin")(
      "name", po::value<std::string>()->required(), "a name for the token (shown in audit logs)");
  add_database_options(options);
  po::variables_map vm;
  if (!parse(args, options, vm, "patrolctl token create --role R --name N [--db FILE]")) return 0;
  const auto role = storage::parse_role(option(vm, "role"));
  if (!role)
    throw UsageError("--role: '" + option(vm, "role") + "' is not viewer, operator or admin");
  const std::string name = option(vm, "name");
  if (name.empty() || name.size() > 64) throw UsageError("--name: must be 1 to 64 characters");

  const std::filesystem::path file = database_file(vm);
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path());
  storage::Database db(file);
  storage::TokenRepository tokens(db);
  const std::string token = api::generate_token();
  try {
    tokens.create(name, *role, api::hash_token(token), actor(), unix_now());
  } catch (const storage::StorageError& e) {
    if (e.kind() == storage::StorageErrorKind::kConstraint) {
      throw std::runtime_error("a token named '" + name + "' exists already");
    }
    throw;
  }
  // The secret is printed this once and never stored; stderr says so, stdout is the token.
  std::cerr << "token '" << name << "' (" << storage::to_string(*role) << ") created in "
            << file.string() << "; it is shown only now:\n";
  std::cout << token << "\n";
  return 0;
}

int token_list(const std::vector<std::string>& args) {
  po::options_description options("patrolctl token list");
  add_database_options(options);
  po::variables_map vm;
  if (!parse(args, options, vm, "patrolctl token list [--db FILE]")) return 0;
  storage::Database db(database_file(vm));
  for (const auto& t : storage::TokenRepository(db).list()) {
    std::cout << std::left << std::setw(24) << t.name << std::setw(10) << storage::to_string(t.role)
              << (t.revoked_at ? "revoked" : "active") << "\n";
  }
  return 0;
}

int token_revoke(const std::vector<std::string>& args) {
  po::options_description options("patrolctl token revoke");
  options.add_options()("name", po::value<std::string>()->required(), "the token's name");
  add_database_options(options);
  po::variables_map vm;
  if (!parse(args, options, vm, "patrolctl token revoke --name N [--db FILE]")) return 0;
  storage::Database db(database_file(vm));
  if (!storage::TokenRepository(db).revoke(option(vm, "name"), actor(), unix_now())) {
    throw std::runtime_error("no active token named '" + option(vm, "name") + "'");
  }
  std::cerr << "token '" << option(vm, "name") << "' revoked\n";
  return 0;
}

}  // namespace patrol::cli
