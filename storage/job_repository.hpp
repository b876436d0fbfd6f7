#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "storage/alarm_repository.hpp"
#include "storage/database.hpp"

namespace patrol::storage {

enum class JobState { kQueued, kRunning, kSucceeded, kFailed, kCancelled };
const char* to_string(JobState state);
std::optional<JobState> parse_job_state(const std::string& name);
/// Succeeded, failed and cancelled jobs never change again.
bool is_final(JobState state);

/// A unit of work of the daemon's job pool (model build, detection, backup, ...).
struct Job {
  std::int64_t id = 0;
  std::string kind;  ///< "db.backup", "webhook.test", "model.build", "detection"
  JobState state = JobState::kQueued;
  double progress = 0.0;  ///< 0..1
  nlohmann::json params = nlohmann::json::object();
  std::optional<nlohmann::json> result;
  std::optional<std::string> error;
  double created_at = 0.0;
  std::optional<double> started_at;
  std::optional<double> finished_at;
};

/// Jobs as they move queued -> running -> succeeded / failed / cancelled. Every change
/// appends its event (job.queued, job.started, job.progress, job.finished) in the same
/// transaction, so the websocket stream and a reconnecting client see exactly what
/// committed.
class JobRepository {
 public:
  explicit JobRepository(Database& db) : db_(db) {}

  Job create(const std::string& kind, const nlohmann::json& params, double now);
  Job start(std::int64_t id, double now);
  Job progress(std::int64_t id, double fraction, const std::string& stage, double now);
  /// Ends a job; `state` must be final.
  Job finish(std::int64_t id, JobState state, const std::optional<nlohmann::json>& result,
             const std::optional<std::string>& error, double now);

  std::optional<Job> find(std::int64_t id);
  Page<Job> list(std::optional<JobState> state, int limit, std::optional<std::int64_t> cursor);

  /// Marks every queued or running job failed with `reason` (the daemon calls it at
  /// start: whatever was running when the process died did not finish). Returns how many.
  int fail_unfinished(const std::string& reason, double now);

 private:
  Database& db_;
};

nlohmann::json to_json(const Job& job);

}  // namespace patrol::storage
