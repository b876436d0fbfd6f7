#pragma once

#include <chrono>
#include <optional>
#include <string>

namespace patrol::daemon {

/// sd_notify(3) through libsystemd: READY=1, STATUS=..., WATCHDOG=1, STOPPING=1,
/// RELOADING=1. Every call is a no-op when the daemon is not run by systemd
/// (NOTIFY_SOCKET unset), so the same binary runs from a shell.
class SystemdNotifier {
 public:
  void ready(const std::string& status);
  void status(const std::string& status);
  void reloading();
  void stopping(const std::string& status);
  void watchdog();
  /// The watchdog interval systemd expects pings within (WatchdogSec), when enabled.
  static std::optional<std::chrono::microseconds> watchdog_interval();
};

}  // namespace patrol::daemon
