#include "daemon/service/systemd_notify.hpp"

#include <systemd/sd-daemon.h>

namespace patrol::daemon {
namespace {

void notify(const std::string& state) {
  // unset_environment = 0: children (none) and later calls keep NOTIFY_SOCKET.
  sd_notify(0, state.c_str());
}

}  // namespace

void SystemdNotifier::ready(const std::string& status) { notify("READY=1\nSTATUS=" + status); }

void SystemdNotifier::status(const std::string& status) { notify("STATUS=" + status); }

void SystemdNotifier::reloading() { notify("RELOADING=1"); }

void SystemdNotifier::stopping(const std::string& status) {
  notify("STOPPING=1\nSTATUS=" + status);
}

void SystemdNotifier::watchdog() { notify("WATCHDOG=1"); }

std::optional<std::chrono::microseconds> SystemdNotifier::watchdog_interval() {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) <= 0 || usec == 0) return std::nullopt;
  return std::chrono::microseconds(usec);
}

}  // namespace patrol::daemon
