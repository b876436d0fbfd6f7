#pragma once

#include <SQLiteCpp/Database.h>
#include <SQLiteCpp/Transaction.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "storage/storage_error.hpp"

namespace patrol::storage {

struct DatabaseOptions {
  /// How long a connection waits for a lock before SQLITE_BUSY, milliseconds.
  int busy_timeout_ms = 5000;
  /// Read-only connections kept for concurrent readers (API threads, jobs).
  int readers = 4;
  /// WAL size (bytes) past which a write triggers a RESTART checkpoint. SQLite's own
  /// auto-checkpoint is PASSIVE and never catches up while readers keep old snapshots,
  /// so the WAL would grow without bound under a busy dashboard.
  std::int64_t wal_checkpoint_bytes = 16 << 20;
  /// synchronous=FULL: a robot loses power, and an alarm acknowledged as stored must
  /// survive that, not only a process crash (NORMAL only survives the latter in WAL mode).
  bool synchronous_full = true;
};

/// One SQLite database file: one writer connection (serialised by a mutex, every write
/// transaction BEGIN IMMEDIATE) and a pool of read-only connections.
///
/// Opening migrates the schema forward (PRAGMA user_version); a file written by a newer
/// version, a file that is not a database, or a damaged one is refused with a
/// StorageError and left untouched.
class Database {
 public:
  explicit Database(const std::filesystem::path& path, DatabaseOptions options = {});
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  /// Runs `work` in a BEGIN IMMEDIATE transaction on the writer connection and commits;
  /// any exception rolls back, so no partial rows are ever left. SQLite errors are
  /// translated to StorageError.
  template <typename Work>
  auto write(Work&& work) -> decltype(work(std::declval<SQLite::Database&>())) {
    std::lock_guard lock(writer_mutex_);
    return translate_errors([&] {
      SQLite::Transaction tx(*writer_, SQLite::TransactionBehavior::IMMEDIATE);
      if constexpr (std::is_void_v<decltype(work(*writer_))>) {
        work(*writer_);
        tx.commit();
        after_commit();
      } else {
        auto result = work(*writer_);
        tx.commit();
        after_commit();
        return result;
      }
    });
  }

  /// Runs `work` in a read transaction (one consistent snapshot) on a pooled reader.
  template <typename Work>
  auto read(Work&& work) -> decltype(work(std::declval<SQLite::Database&>())) {
    Lease lease(*this);
    return translate_errors([&] {
      SQLite::Transaction tx(*lease.db, SQLite::TransactionBehavior::DEFERRED);
      return work(*lease.db);
    });
  }

  const std::filesystem::path& path() const { return path_; }
  int schema_version();

  /// Bytes of the WAL file now (0 when absent).
  std::int64_t wal_bytes() const;
  /// Checkpoints and truncates the WAL, waiting up to the busy timeout for readers.
  void checkpoint();

  /// A consistent copy of the whole database at `out` (VACUUM INTO), while others work.
  void backup_to(const std::filesystem::path& out);

  /// Problems PRAGMA integrity_check and foreign_key_check find; empty when healthy.
  std::vector<std::string> integrity_problems();

  /// Runs `f`, turning SQLite's exceptions into StorageError with a helpful message.
  template <typename F>
  auto translate_errors(F&& f) -> decltype(f()) {
    try {
      return f();
    } catch (const SQLite::Exception& e) {
      throw_storage_error(e);
    }
  }

 private:
  struct Lease {
    explicit Lease(Database& owner);
    ~Lease();
    Database& owner;
    std::unique_ptr<SQLite::Database> db;
  };

  [[noreturn]] void throw_storage_error(const SQLite::Exception& e) const;
  void after_commit();

  std::filesystem::path path_;
  DatabaseOptions options_;
  std::mutex writer_mutex_;
  std::unique_ptr<SQLite::Database> writer_;
  std::mutex pool_mutex_;
  std::condition_variable pool_cv_;
  std::vector<std::unique_ptr<SQLite::Database>> readers_;
};

}  // namespace patrol::storage
