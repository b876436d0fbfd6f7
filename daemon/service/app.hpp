#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "daemon/service/config.hpp"

namespace patrol::daemon {

/// What the command line says; each given value overrides the configuration file.
struct CommandLine {
  std::optional<std::filesystem::path> config_file;
  std::optional<std::string> listen;
  std::optional<std::filesystem::path> state_dir;
};

/// Defaults, then $STATE_DIRECTORY (systemd), then the file, then the command line.
/// Without --config, $CONFIGURATION_DIRECTORY/patrold.yaml is read when it exists (and
/// `command_line.config_file` is set to it).
Config resolve_config(CommandLine& command_line);

/// patrold itself: opens storage, starts the job pool, the webhook dispatcher and the
/// API, tells systemd when it is ready, pings the watchdog while its loops make
/// progress, and on SIGTERM stops within the configured grace and returns 0.
/// SIGHUP re-reads the configuration file (the log level applies at once; the rest is
/// logged as needing a restart).
int run_daemon(const Config& config, const std::optional<std::filesystem::path>& config_file);

}  // namespace patrol::daemon
