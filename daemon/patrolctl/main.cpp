// patrolctl: the command-line tool for datasets, the simulator, scans and API tokens.
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "daemon/patrolctl/cli.hpp"

namespace {

using Command = int (*)(const std::vector<std::string>&);

struct Entry {
  Command run;
  const char* help;
};

const std::map<std::string, Entry>& commands() {
  using namespace patrol::cli;
  static const std::map<std::string, Entry> table = {
      {"sim record", {sim_record, "record a route of a simulated scene as a dataset"}},
      {"sim render", {sim_render, "render one camera image of a simulated scene"}},
      {"scan colourise", {scan_colourise, "write the coloured cloud of one scan as PLY"}},
      {"dataset import-rgbd", {dataset_import_rgbd, "import a folder of RGB-D frames"}},
      {"dataset check", {dataset_check, "read and validate every scan of a dataset"}},
      {"db info", {db_info, "schema version, size and row counts of a database"}},
      {"db check", {db_check, "integrity and consistency checks; exit 1 on any problem"}},
      {"db backup", {db_backup, "a consistent copy of a database while patrold runs"}},
      {"db prune", {db_prune, "let old patrol stops' raw scans, clouds and crops go (retention)"}},
      {"cloud render", {cloud_render, "draw a PLY cloud as a PNG (oblique or top view)"}},
      {"model build", {model_build, "build the reference model of a recorded tour"}},
      {"register",
       {register_scans, "register every scan of a dataset against a model, no pose estimate"}},
      {"eval",
       {eval_scene, "teach, patrol, register, detect and fuse a simulated scene; score it"}},
      {"detect",
       {detect_scans, "detect changes in a dataset against a model: clouds, regions, map"}},
      {"emulate lms200", {emulate_lms200, "emulate a SICK LMS 200 seeing a scene, on a pty"}},
      {"emulate ptu", {emulate_ptu, "emulate a FLIR/DP pan-tilt unit on a pty"}},
      {"emulate powercube",
       {emulate_powercube, "emulate an Amtec PowerCube wrist (M5 over RS-232) on a pty"}},
      {"token create", {token_create, "create an API token (printed once) with a role"}},
      {"token list", {token_list, "list API tokens and their roles"}},
      {"token revoke", {token_revoke, "revoke an API token by name"}},
  };
  return table;
}

void print_commands(std::ostream& out) {
  out << "usage: patrolctl <group> <command> [options]   (--help after a command for its "
         "options)\ncommands:\n";
  for (const auto& [name, e] : commands()) out << "  " << name << "\t" << e.help << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h") {
    print_commands(args.empty() ? std::cerr : std::cout);
    return args.empty() ? 2 : 0;
  }
  // "<group> <command>", or a command of one word ("register").
  std::string name = args.size() >= 2 ? args[0] + " " + args[1] : args[0];
  auto it = commands().find(name);
  if (it == commands().end() && commands().count(args[0]) != 0) {
    name = args[0];
    it = commands().find(name);
  }
  const std::size_t words = name.find(' ') == std::string::npos ? 1 : 2;
  if (it == commands().end()) {
    std::cerr << "patrolctl: unknown command '" << name << "'\n";
    print_commands(std::cerr);
    return 2;
  }
  try {
    return it->second.run({args.begin() + static_cast<std::ptrdiff_t>(words), args.end()});
  } catch (const patrol::cli::UsageError& e) {
    std::cerr << "patrolctl " << name << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "patrolctl " << name << ": error: " << e.what() << "\n";
    return 1;
  }
}
