// patrold: the patrol robot daemon. See docs/configuration.md for its configuration.
#include <boost/program_options.hpp>
#include <iostream>

#include "daemon/service/app.hpp"

namespace po = boost::program_options;

int main(int argc, char** argv) {
  po::options_description options("patrold options");
  options.add_options()("help,h", "show this help")("version", "print the version")(
      "config,c", po::value<std::string>(), "configuration file (YAML); see docs/configuration.md")(
      "listen,l", po::value<std::string>(), "HOST:PORT to listen on (default 127.0.0.1:8080)")(
      "state-dir,s", po::value<std::string>(),
      "state directory (default ./var, or $STATE_DIRECTORY under systemd)")(
      "check-config", "validate the configuration, print the effective values and exit");
  po::variables_map vm;
  try {
    po::store(po::parse_command_line(argc, argv, options), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    std::cerr << "patrold: " << e.what() << "\n" << options;
    return 2;
  }
  if (vm.count("help")) {
    std::cout << options;
    return 0;
  }
  if (vm.count("version")) {
    std::cout << "patrold " << PATROL_VERSION << "\n";
    return 0;
  }
  patrol::daemon::CommandLine cl;
  if (vm.count("config")) cl.config_file = vm["config"].as<std::string>();
  if (vm.count("listen")) cl.listen = vm["listen"].as<std::string>();
  if (vm.count("state-dir")) cl.state_dir = vm["state-dir"].as<std::string>();
  try {
    const patrol::daemon::Config config = patrol::daemon::resolve_config(cl);
    if (vm.count("check-config")) {
      std::cout << "configuration OK: listen " << config.listen_host << ":" << config.listen_port
                << ", state " << config.state_dir.string() << ", database "
                << config.database_path().string() << ", hardware " << config.hardware_mode << "\n";
      return 0;
    }
    return patrol::daemon::run_daemon(config, cl.config_file);
  } catch (const patrol::daemon::ConfigError& e) {
    std::cerr << "patrold: configuration: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "patrold: " << e.what() << "\n";
    return 1;
  }
}
