#include "daemon/service/job_pool.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "../../api/api_fixture.hpp"

namespace patrol::daemon {
namespace {

using patrol::testing::Gate;
using patrol::testing::TempDir;

struct Pool {
  TempDir dir;
  storage::Database db{dir / "p.db"};
  api::Metrics metrics;
  int committed = 0;
  std::mutex mutex;
  JobPool pool{db, JobPoolParams{1, 1, 3, std::chrono::milliseconds(0)}, [] { return 10.0; },
               [this] {
                 std::lock_guard lock(mutex);
                 ++committed;
               },
               metrics};

  storage::JobState wait_final(std::int64_t id) {
    for (int i = 0; i < 1000; ++i) {
      const auto job = pool.find(id);
      if (job && storage::is_final(job->state)) return job->state;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return storage::JobState::kRunning;
  }
  void wait_running() {
    for (int i = 0; i < 1000 && pool.stats().running == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
};

TEST(JobPool, RunsRecordsResultAndProgress) {
  Pool p;
  const auto id = p.pool.submit("t", {{"a", 1}}, [](JobContext& ctx) {
    ctx.progress(0.5, "half");
    return nlohmann::json{{"answer", 42}};
  });
  ASSERT_EQ(p.wait_final(id), storage::JobState::kSucceeded);
  const auto job = *p.pool.find(id);
  EXPECT_EQ((*job.result)["answer"], 42);
  EXPECT_DOUBLE_EQ(job.progress, 1.0);
  EXPECT_EQ(job.params["a"], 1);
  // queued, started, progress, finished: each an event in the log.
  const auto events = storage::EventLog(p.db).since(0, 10);
  ASSERT_EQ(events.size(), 4U);
  EXPECT_EQ(events[2].type, "job.progress");
  EXPECT_EQ(events[2].payload["stage"], "half");
  EXPECT_EQ(events[3].payload["state"], "succeeded");
}

TEST(JobPool, FailureKeepsTheMessage) {
  Pool p;
  const auto id = p.pool.submit(
      "t", {}, [](JobContext&) -> nlohmann::json { throw std::runtime_error("camera unplugged"); });
  ASSERT_EQ(p.wait_final(id), storage::JobState::kFailed);
  EXPECT_EQ(*p.pool.find(id)->error, "camera unplugged");
}

TEST(JobPool, FullQueueIsRefusedNotGrown) {
  Pool p;  // 1 worker, queue 1
  Gate gate;
  const auto first = p.pool.submit("t", {}, [&](JobContext&) {
    gate.wait();
    return nlohmann::json{};
  });
  p.wait_running();
  p.pool.submit("t", {}, [](JobContext&) { return nlohmann::json{}; });
  try {
    p.pool.submit("t", {}, [](JobContext&) { return nlohmann::json{}; });
    ADD_FAILURE() << "a third job was accepted";
  } catch (const api::QueueFull& e) {
    EXPECT_EQ(e.retry_after_s(), 3);
  }
  gate.open();
  EXPECT_EQ(p.wait_final(first), storage::JobState::kSucceeded);
}

TEST(JobPool, CancelRunningStopsAtCheckpoint) {
  Pool p;
  std::atomic<bool> started{false};
  const auto id = p.pool.submit("t", {}, [&](JobContext& ctx) {
    started = true;
    for (;;) {
      ctx.checkpoint();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return nlohmann::json{};
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(p.pool.cancel(id, {"op", storage::Role::kOperator, false}),
            api::JobService::CancelOutcome::kRequested);
  EXPECT_EQ(p.wait_final(id), storage::JobState::kCancelled);
  EXPECT_EQ(p.pool.cancel(id, {"op", storage::Role::kOperator, false}),
            api::JobService::CancelOutcome::kAlreadyFinished);
  EXPECT_EQ(p.pool.cancel(999, {"op", storage::Role::kOperator, false}),
            api::JobService::CancelOutcome::kNotFound);
}

TEST(JobPool, ShutdownRecordsAJobThatWillNotStopAsFailed) {
  Pool p;
  Gate gate;
  std::atomic<bool> started{false};
  const auto stuck = p.pool.submit("t", {}, [&](JobContext&) {
    started = true;
    gate.wait();  // ignores cancellation
    return nlohmann::json{};
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_FALSE(p.pool.shutdown(std::chrono::milliseconds(50)));
  const auto job = *p.pool.find(stuck);
  EXPECT_EQ(job.state, storage::JobState::kFailed);
  EXPECT_NE(job.error->find("interrupted by shutdown"), std::string::npos);
  EXPECT_THROW(p.pool.submit("t", {}, [](JobContext&) { return nlohmann::json{}; }),
               api::QueueFull);
  gate.open();  // let the detached worker end before the fixture goes away
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
}

TEST(JobPool, AJobStoppedByShutdownAtACheckpointIsFailedNotCancelled) {
  Pool p;
  std::atomic<bool> started{false};
  const auto id = p.pool.submit("t", {}, [&](JobContext& ctx) {
    started = true;
    for (;;) {
      ctx.checkpoint();
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return nlohmann::json{};
  });
  while (!started) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_TRUE(p.pool.shutdown(std::chrono::milliseconds(2000)));
  const auto job = *p.pool.find(id);
  // Nobody cancelled it: it did not do its work because the daemon stopped.
  EXPECT_EQ(job.state, storage::JobState::kFailed);
  EXPECT_NE(job.error->find("shut down"), std::string::npos) << *job.error;
}

TEST(JobRepository, UnfinishedJobsOfACrashedRunAreFailed) {
  TempDir dir;
  storage::Database db(dir / "p.db");
  storage::JobRepository jobs(db);
  const auto queued = jobs.create("a", {}, 1.0).id;
  const auto running = jobs.create("b", {}, 1.0).id;
  jobs.start(running, 2.0);
  const auto done = jobs.create("c", {}, 1.0).id;
  jobs.start(done, 2.0);
  jobs.finish(done, storage::JobState::kSucceeded, nlohmann::json{{"x", 1}}, std::nullopt, 3.0);
  EXPECT_EQ(jobs.fail_unfinished("interrupted", 4.0), 2);
  EXPECT_EQ(jobs.find(queued)->state, storage::JobState::kFailed);
  EXPECT_EQ(*jobs.find(running)->error, "interrupted");
  EXPECT_EQ(jobs.find(done)->state, storage::JobState::kSucceeded);
  EXPECT_THROW(jobs.finish(done, storage::JobState::kFailed, std::nullopt, "x", 5.0),
               storage::StorageError);
}

}  // namespace
}  // namespace patrol::daemon
