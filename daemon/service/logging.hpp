#pragma once

#include <string>

namespace patrol::daemon {

/// Sets up spdlog: to the journal (with PRIORITY, SYSLOG_IDENTIFIER=patrold,
/// PATROL_COMPONENT and PATROL_JOB_ID fields) when stderr is connected to journald
/// ($JOURNAL_STREAM), to stderr with time, level and component otherwise. Components
/// are the logger names: "daemon", "api", "jobs", "webhooks".
void setup_logging(const std::string& level);
/// Changes the level of every logger (SIGHUP reload).
void set_log_level(const std::string& level);

}  // namespace patrol::daemon
