#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "api/auth.hpp"
#include "storage/job_repository.hpp"
#include "storage/webhook_repository.hpp"

namespace patrol::api {

/// A service's job queue is full: the router answers 503 with Retry-After instead of
/// letting the queue grow without bound.
class QueueFull : public std::runtime_error {
 public:
  QueueFull(const std::string& what, int retry_after_s)
      : std::runtime_error(what), retry_after_s_(retry_after_s) {}
  int retry_after_s() const { return retry_after_s_; }

 private:
  int retry_after_s_;
};

/// The daemon's job pool as the /jobs routes see it.
class JobService {
 public:
  enum class CancelOutcome {
    kNotFound,
    kAlreadyFinished,
    kCancelled,  ///< it was queued and will never run
    kRequested,  ///< it is running and stops at its next checkpoint
  };
  virtual ~JobService() = default;
  virtual std::optional<storage::Job> find(std::int64_t id) = 0;
  virtual storage::Page<storage::Job> list(std::optional<storage::JobState> state, int limit,
                                           std::optional<std::int64_t> cursor) = 0;
  virtual CancelOutcome cancel(std::int64_t id, const Principal& by) = 0;
};

/// What the daemon offers the routes besides storage: its status, and operations that
/// run as jobs (each returns the job id, or throws QueueFull).
class DaemonService {
 public:
  virtual ~DaemonService() = default;
  /// Hardware, jobs, current patrol, as GET /api/v1/status shows it.
  virtual nlohmann::json status() = 0;
  /// Throws an ApiError (422) saying why `url` may not receive webhooks (destination
  /// policy: allow-list, no link-local, loopback only when configured).
  virtual void check_webhook_destination(const std::string& url) = 0;
  /// The signing secret of a new subscription: `given` when it is a valid Standard
  /// Webhooks secret (else an ApiError 422 on "secret"), a fresh random one otherwise.
  virtual std::string webhook_secret(const std::optional<std::string>& given) = 0;
  /// Sends one signed test delivery to `hook` as a job; the job's result says what the
  /// receiver answered.
  virtual std::int64_t test_webhook(const storage::Webhook& hook, const Principal& by) = 0;
  /// An online copy of the database into the state directory's backups/, as a job.
  virtual std::int64_t backup(const Principal& by) = 0;
};

}  // namespace patrol::api
