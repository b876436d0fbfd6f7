#include "daemon/service/logging.hpp"

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/ansicolor_sink.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <syslog.h>
#include <systemd/sd-journal.h>

#include <cstdlib>
#include <mutex>

#include "daemon/service/job_pool.hpp"

namespace patrol::daemon {
namespace {

int syslog_priority(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug:
      return LOG_DEBUG;
    case spdlog::level::info:
      return LOG_INFO;
    case spdlog::level::warn:
      return LOG_WARNING;
    case spdlog::level::err:
      return LOG_ERR;
    case spdlog::level::critical:
      return LOG_CRIT;
    default:
      return LOG_INFO;
  }
}

/// Structured journal entries: the component and the job are fields a `journalctl
/// PATROL_JOB_ID=12` can select on, not only words in the message.
class JournalSink : public spdlog::sinks::base_sink<std::mutex> {
 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    const std::string component(msg.logger_name.data(), msg.logger_name.size());
    const std::string job = std::to_string(current_job_id());
    sd_journal_send("MESSAGE=%.*s", static_cast<int>(msg.payload.size()), msg.payload.data(),
                    "PRIORITY=%d", syslog_priority(msg.level), "SYSLOG_IDENTIFIER=patrold",
                    "PATROL_COMPONENT=%s", component.c_str(), "PATROL_JOB_ID=%s",
                    job == "0" ? "" : job.c_str(), nullptr);
  }
  void flush_() override {}
};

/// journald sets JOURNAL_STREAM to the device:inode of the stream it gave us as stderr.
bool stderr_is_journal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  const std::string expected = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  return expected == stream;
}

}  // namespace

void setup_logging(const std::string& level) {
  spdlog::sink_ptr sink;
  if (stderr_is_journal()) {
    sink = std::make_shared<JournalSink>();
  } else {
    auto console = std::make_shared<spdlog::sinks::ansicolor_stderr_sink_mt>();
    console->set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%-5l%$ [%n] %v");
    sink = console;
  }
  for (const char* name : {"daemon", "api", "jobs", "webhooks", "pipeline", "hardware"}) {
    if (spdlog::get(name)) spdlog::drop(name);
    auto logger = std::make_shared<spdlog::logger>(name, sink);
    spdlog::register_logger(logger);
  }
  spdlog::set_default_logger(spdlog::get("daemon"));
  set_log_level(level);
  spdlog::flush_on(spdlog::level::warn);
}

void set_log_level(const std::string& level) {
  const auto parsed = spdlog::level::from_str(level);
  spdlog::apply_all([parsed](const std::shared_ptr<spdlog::logger>& l) { l->set_level(parsed); });
}

}  // namespace patrol::daemon
