#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/metrics.hpp"
#include "api/services.hpp"
#include "storage/job_repository.hpp"

namespace patrol::daemon {

struct JobPoolParams {
  int workers = 1;        ///< jobs run at once (model builds and detections are CPU-bound)
  std::size_t queue = 8;  ///< jobs waiting; one more is refused with QueueFull (503)
  int retry_after_s = 5;  ///< what the 503 tells a client to wait
  /// Progress is stored (and announced) at most this often per job; the last one always.
  std::chrono::milliseconds progress_interval{500};
};

/// Thrown from JobContext::checkpoint when the job was cancelled; the pool records it.
struct JobCancelled {};

/// What a running job sees of the pool.
class JobContext {
 public:
  std::int64_t id() const { return id_; }
  bool cancel_requested() const { return cancel_->load(); }
  /// Throws JobCancelled when the job was cancelled; call between steps.
  void checkpoint() const {
    if (cancel_requested()) throw JobCancelled{};
  }
  /// Records progress (0..1) with the stage it is in.
  void progress(double fraction, const std::string& stage);

 private:
  friend class JobPool;
  JobContext(std::int64_t id, std::shared_ptr<std::atomic<bool>> cancel, class JobPool& pool)
      : id_(id), cancel_(std::move(cancel)), pool_(pool) {}
  std::int64_t id_;
  std::shared_ptr<std::atomic<bool>> cancel_;
  class JobPool& pool_;
  std::chrono::steady_clock::time_point last_progress_{};
};

/// The bounded job pool: a fixed number of workers and a fixed queue, every job stored
/// with its state, progress and outcome (storage::JobRepository), so a job is visible
/// by id, can be cancelled, and is reported failed after a crash or a hard stop.
class JobPool : public api::JobService {
 public:
  using Work = std::function<nlohmann::json(JobContext&)>;

  JobPool(storage::Database& db, JobPoolParams params, std::function<double()> now,
          std::function<void()> events_committed, api::Metrics& metrics);
  ~JobPool() override;
  JobPool(const JobPool&) = delete;
  JobPool& operator=(const JobPool&) = delete;

  /// Queues `work`; the job id. Throws api::QueueFull when the queue is full or the pool
  /// is shutting down.
  std::int64_t submit(const std::string& kind, const nlohmann::json& params, Work work);

  std::optional<storage::Job> find(std::int64_t id) override;
  storage::Page<storage::Job> list(std::optional<storage::JobState> state, int limit,
                                   std::optional<std::int64_t> cursor) override;
  CancelOutcome cancel(std::int64_t id, const api::Principal& by) override;

  struct Stats {
    std::size_t queued = 0;
    std::size_t running = 0;
    int workers = 0;
    std::size_t capacity = 0;
  };
  Stats stats();

  /// Refuses new jobs, cancels the queued ones, asks running ones to stop and waits up
  /// to `grace` for them. Jobs still running then are recorded failed ("interrupted by
  /// shutdown"); returns false in that case (their threads are left to the process exit).
  bool shutdown(std::chrono::milliseconds grace);

  /// Progress of the workers: bumped whenever a worker takes, finishes or reports on a
  /// job, or idles; the watchdog compares it between pings.
  std::uint64_t heartbeat() const { return heartbeat_.load(); }

 private:
  friend class JobContext;
  struct Pending {
    std::int64_t id = 0;
    std::string kind;
    Work work;
    std::shared_ptr<std::atomic<bool>> cancel;
  };
  void worker_loop();
  void run(Pending job);
  void record_progress(JobContext& ctx, double fraction, const std::string& stage);

  storage::JobRepository repo_;
  JobPoolParams params_;
  std::function<double()> now_;
  std::function<void()> events_committed_;
  api::Metrics& metrics_;

  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::deque<Pending> queue_;
  std::map<std::int64_t, std::shared_ptr<std::atomic<bool>>> running_;
  bool stopping_ = false;
  std::atomic<std::uint64_t> heartbeat_{0};
  std::vector<std::thread> workers_;
};

/// The id of the job the calling thread runs (0 outside jobs), for log context.
std::int64_t current_job_id();

}  // namespace patrol::daemon
