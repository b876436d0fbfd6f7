#include <SQLiteCpp/Statement.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <set>
#include <thread>

#include "storage/database.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

/// Starts the writer, lets it commit `alarms_before_kill` alarms, waits `delay` more so
/// the kill lands at a random point inside a later transaction, kills it with SIGKILL,
/// and returns the alarm ids it reported as committed. Counting commits rather than
/// sleeping a fixed time keeps the test meaningful on a slow or loaded machine.
std::set<std::int64_t> run_and_kill(const std::filesystem::path& db, unsigned seed,
                                    int alarms_before_kill, std::chrono::microseconds delay) {
  int out[2];
  EXPECT_EQ(::pipe(out), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(out[1], STDOUT_FILENO);
    ::close(out[0]);
    ::close(out[1]);
    const std::string seed_arg = std::to_string(seed);
    ::execl(PATROL_CRASH_WRITER, PATROL_CRASH_WRITER, db.c_str(), seed_arg.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(out[1]);
  std::set<std::int64_t> committed;
  FILE* in = ::fdopen(out[0], "r");
  long long id = 0;
  while (static_cast<int>(committed.size()) < alarms_before_kill &&
         std::fscanf(in, "alarm %lld\n", &id) == 1) {
    committed.insert(id);
  }
  std::this_thread::sleep_for(delay);
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status)) << "writer exited by itself, status " << status;
  while (std::fscanf(in, "alarm %lld\n", &id) == 1) committed.insert(id);
  std::fclose(in);
  return committed;
}

TEST(CrashSafety, SigkillWhileWritingLosesNothingCommitted) {
  TempDir dir;
  const auto path = dir / "p.db";
  std::mt19937 rng(20261213);
  std::uniform_int_distribution<int> alarms(1, 4);
  std::uniform_int_distribution<int> delay_us(0, 40000);
  std::set<std::int64_t> committed;
  constexpr int kIterations = 40;
  for (int i = 0; i < kIterations; ++i) {
    const auto ids = run_and_kill(path, static_cast<unsigned>(i), alarms(rng),
                                  std::chrono::microseconds(delay_us(rng)));
    committed.insert(ids.begin(), ids.end());
    Database db(path);
    const auto problems = db.integrity_problems();
    ASSERT_TRUE(problems.empty()) << "after kill " << i << ": " << problems.front();
  }
  // At least one committed alarm per kill, by construction of run_and_kill.
  ASSERT_GE(committed.size(), static_cast<std::size_t>(kIterations));
  Database db(path);
  db.read([&](SQLite::Database& c) {
    SQLite::Statement alarm(c, "SELECT COUNT(*) FROM alarms WHERE id = ?");
    SQLite::Statement outbox(
        c,
        "SELECT COUNT(*) FROM outbox o JOIN events e ON e.seq = o.event_seq "
        "WHERE e.type = 'alarm.raised' AND json_extract(e.payload_json, '$.id') = ?");
    for (std::int64_t id : committed) {
      alarm.bind(1, id);
      ASSERT_TRUE(alarm.executeStep());
      EXPECT_EQ(alarm.getColumn(0).getInt(), 1) << "alarm " << id << " was reported but is gone";
      alarm.reset();
      outbox.bind(1, id);
      ASSERT_TRUE(outbox.executeStep());
      EXPECT_EQ(outbox.getColumn(0).getInt(), 1) << "alarm " << id << " lost its delivery";
      outbox.reset();
    }
  });
}

}  // namespace
}  // namespace patrol::storage
