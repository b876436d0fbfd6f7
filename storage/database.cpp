#include "storage/database.hpp"

#include <sqlite3.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "storage/migrations.hpp"

namespace patrol::storage {
namespace {

constexpr std::string_view kSqliteMagic{"SQLite format 3\0", 16};

/// SQLite opens any file lazily and only complains on first read; checking the magic
/// first gives a clear message and guarantees we never touch a file that is not ours.
void require_sqlite_file(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec) || std::filesystem::file_size(path, ec) == 0) return;
  std::ifstream in(path, std::ios::binary);
  std::array<char, 16> head{};
  in.read(head.data(), head.size());
  if (in.gcount() != static_cast<std::streamsize>(head.size()) ||
      std::string_view(head.data(), head.size()) != kSqliteMagic) {
    throw StorageError(
        StorageErrorKind::kNotADatabase,
        path.string() + ": not an SQLite database (bad file header); left untouched");
  }
}

}  // namespace

const char* to_string(StorageErrorKind kind) {
  switch (kind) {
    case StorageErrorKind::kNotADatabase:
      return "not_a_database";
    case StorageErrorKind::kCorrupt:
      return "corrupt";
    case StorageErrorKind::kNewerSchema:
      return "newer_schema";
    case StorageErrorKind::kReadOnly:
      return "read_only";
    case StorageErrorKind::kDiskFull:
      return "disk_full";
    case StorageErrorKind::kBusy:
      return "busy";
    case StorageErrorKind::kCannotOpen:
      return "cannot_open";
    case StorageErrorKind::kConstraint:
      return "constraint";
    case StorageErrorKind::kNotFound:
      return "not_found";
    case StorageErrorKind::kOutdated:
      return "outdated";
    case StorageErrorKind::kOther:
      return "other";
  }
  return "other";
}

Database::Database(const std::filesystem::path& path, DatabaseOptions options)
    : path_(path), options_(options) {
  require_sqlite_file(path);
  translate_errors([&] {
    writer_ = std::make_unique<SQLite::Database>(
        path.string(), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE | SQLite::OPEN_NOMUTEX,
        options.busy_timeout_ms);
    // Reading the schema first makes a damaged header fail here, before any write.
    writer_->execAndGet("PRAGMA schema_version");
    writer_->exec("PRAGMA journal_mode = WAL");
    writer_->exec(options.synchronous_full ? "PRAGMA synchronous = FULL"
                                           : "PRAGMA synchronous = NORMAL");
    writer_->exec("PRAGMA foreign_keys = ON");
    // After a checkpoint the WAL file is truncated to this size rather than kept large.
    writer_->exec("PRAGMA journal_size_limit = " + std::to_string(options.wal_checkpoint_bytes));
    migrate(*writer_);
    for (int i = 0; i < options.readers; ++i) {
      auto reader = std::make_unique<SQLite::Database>(
          path.string(), SQLite::OPEN_READONLY | SQLite::OPEN_NOMUTEX, options.busy_timeout_ms);
      readers_.push_back(std::move(reader));
    }
  });
}

Database::~Database() = default;

Database::Lease::Lease(Database& o) : owner(o) {
  std::unique_lock lock(owner.pool_mutex_);
  owner.pool_cv_.wait(lock, [&] { return !owner.readers_.empty(); });
  db = std::move(owner.readers_.back());
  owner.readers_.pop_back();
}

Database::Lease::~Lease() {
  {
    std::lock_guard lock(owner.pool_mutex_);
    owner.readers_.push_back(std::move(db));
  }
  owner.pool_cv_.notify_one();
}

int Database::schema_version() {
  return read([](SQLite::Database& db) { return db.execAndGet("PRAGMA user_version").getInt(); });
}

std::int64_t Database::wal_bytes() const {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path_.string() + "-wal", ec);
  return ec ? 0 : static_cast<std::int64_t>(size);
}

void Database::checkpoint() {
  std::lock_guard lock(writer_mutex_);
  translate_errors([&] { writer_->exec("PRAGMA wal_checkpoint(TRUNCATE)"); });
}

void Database::after_commit() {
  // Called with the writer lock held. TRUNCATE waits (busy handler) for readers on old
  // snapshots to finish, then resets the WAL: this is what bounds it under busy readers.
  if (wal_bytes() > options_.wal_checkpoint_bytes) {
    writer_->exec("PRAGMA wal_checkpoint(TRUNCATE)");
  }
}

void Database::backup_to(const std::filesystem::path& out) {
  std::error_code ec;
  if (std::filesystem::exists(out, ec)) {
    throw StorageError(StorageErrorKind::kOther,
                       out.string() + ": already exists; a backup never overwrites a file");
  }
  Lease lease(*this);
  translate_errors([&] {
    SQLite::Statement vacuum(*lease.db, "VACUUM INTO ?");
    vacuum.bind(1, out.string());
    vacuum.exec();
  });
}

std::vector<std::string> Database::integrity_problems() {
  return read([](SQLite::Database& db) {
    std::vector<std::string> problems;
    SQLite::Statement integrity(db, "PRAGMA integrity_check");
    while (integrity.executeStep()) {
      const std::string row = integrity.getColumn(0).getString();
      if (row != "ok") problems.push_back("integrity_check: " + row);
    }
    SQLite::Statement fk(db, "PRAGMA foreign_key_check");
    while (fk.executeStep()) {
      problems.push_back("foreign key: table " + fk.getColumn(0).getString() + " rowid " +
                         fk.getColumn(1).getString() + " points at a missing " +
                         fk.getColumn(2).getString() + " row");
    }
    // The R*Tree cannot hold a foreign key: check it by hand. Every NDT tile has bounds
    // except one header tile per model (model_repository.cpp), and a ready model has one.
    SQLite::Statement orphans(db,
                              "SELECT 'tile bounds without a tile: id ' || id FROM "
                              "model_tile_bounds WHERE id NOT IN (SELECT id FROM model_tiles) "
                              "UNION ALL SELECT 'model ' || model_id || ' has ' || count(*) || "
                              "' NDT tiles without bounds, expected 1' FROM model_tiles t WHERE "
                              "kind = 'ndt' AND t.id NOT IN (SELECT id FROM model_tile_bounds) "
                              "GROUP BY model_id HAVING count(*) != 1 "
                              "UNION ALL SELECT 'model ' || id || ' is ready but has no NDT' "
                              "FROM models m WHERE status = 'ready' AND NOT EXISTS (SELECT 1 "
                              "FROM model_tiles t WHERE t.model_id = m.id AND kind = 'ndt')");
    while (orphans.executeStep()) problems.push_back(orphans.getColumn(0).getString());
    return problems;
  });
}

void Database::throw_storage_error(const SQLite::Exception& e) const {
  const std::string where = path_.string() + ": ";
  switch (e.getErrorCode()) {
    case SQLITE_NOTADB:
      throw StorageError(StorageErrorKind::kNotADatabase, where + "not a database: " + e.what());
    case SQLITE_CORRUPT:
      throw StorageError(StorageErrorKind::kCorrupt,
                         where + "database is damaged (" + e.what() +
                             "); restore a backup or run 'patrolctl db check'");
    case SQLITE_READONLY:
      throw StorageError(StorageErrorKind::kReadOnly,
                         where + "cannot write: " + e.what() +
                             " (check permissions of the file and its directory)");
    case SQLITE_FULL:
      throw StorageError(StorageErrorKind::kDiskFull,
                         where + "disk full; the transaction was rolled back: " + e.what());
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      throw StorageError(StorageErrorKind::kBusy, where + "database is busy: " + e.what());
    case SQLITE_CANTOPEN: {
      // SQLite says only "unable to open database file"; the operator needs the cause.
      const std::filesystem::path dir =
          path_.has_parent_path() ? path_.parent_path() : std::filesystem::path(".");
      if (!std::filesystem::is_directory(dir)) {
        throw StorageError(StorageErrorKind::kCannotOpen,
                           where + "cannot open: the folder " + dir.string() + " does not exist");
      }
      for (const std::filesystem::path& p : {dir, path_}) {
        if (std::filesystem::exists(p) && ::access(p.c_str(), W_OK) != 0) {
          throw StorageError(StorageErrorKind::kReadOnly,
                             where + "cannot write: " + p.string() + " is not writable (" +
                                 std::strerror(errno) +
                                 "); the database and its -wal and -shm files are written there");
        }
      }
      throw StorageError(StorageErrorKind::kCannotOpen, where + "cannot open: " + e.what());
    }
    case SQLITE_CONSTRAINT:
      throw StorageError(StorageErrorKind::kConstraint, where + e.what());
    case SQLITE_IOERR:
      if (e.getExtendedErrorCode() == SQLITE_IOERR_WRITE ||
          e.getExtendedErrorCode() == SQLITE_IOERR_FSYNC) {
        throw StorageError(StorageErrorKind::kDiskFull,
                           where + "write failed (disk full or failing): " + e.what());
      }
      throw StorageError(StorageErrorKind::kOther, where + "I/O error: " + e.what());
    default:
      throw StorageError(StorageErrorKind::kOther, where + e.what());
  }
}

}  // namespace patrol::storage
