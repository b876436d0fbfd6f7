#include "storage/database.hpp"

#include <SQLiteCpp/Statement.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <thread>

#include "storage/migrations.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

StorageErrorKind open_error(const std::filesystem::path& path) {
  try {
    Database db(path);
  } catch (const StorageError& e) {
    return e.kind();
  }
  return StorageErrorKind::kOther;
}

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

TEST(Database, NewDatabaseIsAtLatestSchemaInWalMode) {
  TempDir dir;
  Database db(dir / "p.db");
  EXPECT_EQ(db.schema_version(), latest_schema_version());
  const std::string mode =
      db.read([](SQLite::Database& c) { return c.execAndGet("PRAGMA journal_mode").getString(); });
  EXPECT_EQ(mode, "wal");
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(Database, MigratesFromEveryEarlierVersion) {
  for (int from = 0; from < latest_schema_version(); ++from) {
    TempDir dir;
    {
      SQLite::Database raw((dir / "p.db").string(), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
      migrate(raw, from);
      EXPECT_EQ(raw.execAndGet("PRAGMA user_version").getInt(), from);
    }
    Database db(dir / "p.db");
    EXPECT_EQ(db.schema_version(), latest_schema_version()) << "from version " << from;
    EXPECT_TRUE(db.integrity_problems().empty()) << "from version " << from;
  }
}

TEST(Database, RefusesNewerSchemaAndLeavesItUntouched) {
  TempDir dir;
  const auto path = dir / "p.db";
  {
    Database db(path);
    db.write([](SQLite::Database& c) {
      c.exec("PRAGMA user_version = " + std::to_string(latest_schema_version() + 1));
    });
    db.checkpoint();
  }
  const std::string before = read_all(path);
  try {
    Database db(path);
    FAIL() << "a newer schema was opened";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kNewerSchema);
    EXPECT_NE(std::string(e.what()).find("newer patrold"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_all(path), before);
}

TEST(Database, RefusesAFileThatIsNotADatabase) {
  TempDir dir;
  const auto path = dir / "notes.txt";
  std::ofstream(path) << "these are not the pages you are looking for\n";
  const std::string before = read_all(path);
  EXPECT_EQ(open_error(path), StorageErrorKind::kNotADatabase);
  EXPECT_EQ(read_all(path), before);
  EXPECT_FALSE(std::filesystem::exists(dir / "notes.txt-wal"));
}

TEST(Database, DamagedPagesAreReportedByIntegrityCheckOrOnOpen) {
  TempDir dir;
  const auto path = dir / "p.db";
  {
    Database db(path);
    db.write([](SQLite::Database& c) {
      for (int i = 0; i < 500; ++i) {
        SQLite::Statement q(c, "INSERT INTO audit_log(at, actor, action, target) VALUES (?,?,?,?)");
        q.bind(1, double(i));
        q.bind(2, std::string(200, 'a'));
        q.bind(3, "x");
        q.bind(4, "y");
        q.exec();
      }
    });
    db.checkpoint();
  }
  // Overwrite a stretch of pages past the header with garbage.
  {
    std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096 * 3);
    const std::string junk(4096 * 4, '\x5a');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  bool reported = false;
  try {
    Database db(path);
    reported = !db.integrity_problems().empty();
  } catch (const StorageError& e) {
    reported = e.kind() == StorageErrorKind::kCorrupt;
  }
  EXPECT_TRUE(reported);
}

// Root ignores permission bits, and CI runs as root: a read-only bind mount in a private
// mount namespace (a forked child, so the test process keeps its mounts) is read-only for
// everyone. Exit codes: 0 as expected, 1 wrong error, 2 no namespace to be had.
int open_in_read_only_mount(const std::filesystem::path& dir) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (::unshare(CLONE_NEWNS) != 0 ||
        ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0 ||
        ::mount(dir.c_str(), dir.c_str(), nullptr, MS_BIND, nullptr) != 0 ||
        ::mount(nullptr, dir.c_str(), nullptr, MS_REMOUNT | MS_BIND | MS_RDONLY, nullptr) != 0) {
      std::_Exit(2);
    }
    int code = 0;
    // An existing database that cannot be written, and a new one that cannot be created:
    // both kReadOnly, naming the file.
    for (const char* name : {"p.db", "new.db"}) {
      try {
        Database db(dir / name);
        db.write([](SQLite::Database& c) {
          c.exec("INSERT INTO audit_log(at, actor, action, target) VALUES (0, 'a', 'b', 'c')");
        });
        std::fprintf(stderr, "%s: opened and written on a read-only mount\n", name);
        code = 1;
      } catch (const StorageError& e) {
        const bool named = std::string(e.what()).find(name) != std::string::npos;
        const bool kind = e.kind() == StorageErrorKind::kReadOnly;
        if (!named || !kind) {
          std::fprintf(stderr, "%s: %s (%s)\n", name, e.what(), to_string(e.kind()));
          code = 1;
        }
      }
    }
    std::_Exit(code);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 1;
}

TEST(Database, ReadOnlyDirectoryGivesAClearError) {
  TempDir dir;
  { Database db(dir / "p.db"); }
  if (::geteuid() != 0) {
    std::filesystem::permissions(
        dir.path(), std::filesystem::perms::owner_read | std::filesystem::perms::owner_exec);
    EXPECT_EQ(open_error(dir / "new.db"), StorageErrorKind::kReadOnly);
    std::filesystem::permissions(dir.path(), std::filesystem::perms::owner_all);
  }
  const int result = open_in_read_only_mount(dir.path());
  if (result == 2) GTEST_SKIP() << "no private mount namespace here (needs CAP_SYS_ADMIN)";
  EXPECT_EQ(result, 0) << "see the child's message above";
}

// A full disk, as SQLite sees it: PRAGMA max_page_count makes the writer's connection
// fail with SQLITE_FULL exactly as a full file system would, without needing one.
TEST(Database, DiskFullIsAClearErrorAndLeavesNoPartialRows) {
  TempDir dir;
  Database db(dir / "p.db");
  const int limit = db.write([](SQLite::Database& c) {
    const int pages = c.execAndGet("PRAGMA page_count").getInt();
    c.exec("PRAGMA max_page_count = " + std::to_string(pages + 8));
    return pages + 8;
  });
  ASSERT_GT(limit, 8);
  const std::string big(256 * 1024, 'x');  // 64 pages of 4 KiB: cannot fit in 8
  try {
    db.write([&](SQLite::Database& c) {
      c.exec("INSERT INTO audit_log(at, actor, action, target) VALUES (1, 'a', 'b', 'c')");
      SQLite::Statement q(c,
                          "INSERT INTO scans(kind, created_at, odometry_json, raw) "
                          "VALUES ('laser', 0, '{}', ?)");
      q.bind(1, big.data(), static_cast<int>(big.size()));
      q.exec();
    });
    FAIL() << "a 256 KiB row fitted into 8 free pages";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kDiskFull) << e.what();
    EXPECT_NE(std::string(e.what()).find("p.db"), std::string::npos) << e.what();
  }
  const int rows = db.read([](SQLite::Database& c) {
    return c.execAndGet("SELECT (SELECT COUNT(*) FROM audit_log) + (SELECT COUNT(*) FROM scans)")
        .getInt();
  });
  EXPECT_EQ(rows, 0);
  // Space back: the same connection writes again.
  db.write([](SQLite::Database& c) { c.exec("PRAGMA max_page_count = 1073741823"); });
  db.write([](SQLite::Database& c) {
    c.exec("INSERT INTO audit_log(at, actor, action, target) VALUES (1, 'a', 'b', 'c')");
  });
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(Database, FailedWorkRollsBackEverything) {
  TempDir dir;
  Database db(dir / "p.db");
  EXPECT_THROW(db.write([](SQLite::Database& c) {
    c.exec("INSERT INTO audit_log(at, actor, action, target) VALUES (1, 'a', 'b', 'c')");
    c.exec("INSERT INTO tokens(name, role, hash, created_at) VALUES ('t', 'nobody', x'00', 0)");
  }),
               StorageError);
  const int rows = db.read(
      [](SQLite::Database& c) { return c.execAndGet("SELECT COUNT(*) FROM audit_log").getInt(); });
  EXPECT_EQ(rows, 0);
}

TEST(Database, WalStaysBoundedWhileReadersAreBusy) {
  TempDir dir;
  DatabaseOptions options;
  options.wal_checkpoint_bytes = 1 << 20;  // 1 MiB, small so the test is quick
  options.synchronous_full = false;
  Database db(dir / "p.db", options);
  std::atomic<bool> stop{false};
  std::atomic<long> reads{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      while (!stop) {
        db.read([](SQLite::Database& c) {
          return c.execAndGet("SELECT COUNT(*), SUM(length(actor)) FROM audit_log").getInt64();
        });
        ++reads;
      }
    });
  }
  std::int64_t max_wal = 0;
  const std::string blob(4000, 'b');
  for (int i = 0; i < 1500; ++i) {  // ~6 MB written in total
    db.write([&](SQLite::Database& c) {
      SQLite::Statement q(c, "INSERT INTO audit_log(at, actor, action, target) VALUES (?,?,?,?)");
      q.bind(1, double(i));
      q.bind(2, blob);
      q.bind(3, "write");
      q.bind(4, "test");
      q.exec();
    });
    max_wal = std::max(max_wal, db.wal_bytes());
  }
  stop = true;
  for (auto& t : readers) t.join();
  EXPECT_GT(reads.load(), 100);
  // One transaction past the threshold, then the TRUNCATE checkpoint resets the WAL: the
  // bound is the threshold plus one transaction's pages, here under 2x the threshold.
  EXPECT_LT(max_wal, 2 * options.wal_checkpoint_bytes) << "max WAL " << max_wal;
}

TEST(Database, BackupIsAConsistentCopyAndNeverOverwrites) {
  TempDir dir;
  Database db(dir / "p.db");
  db.write([](SQLite::Database& c) {
    c.exec("INSERT INTO audit_log(at, actor, action, target) VALUES (1, 'a', 'b', 'c')");
  });
  db.backup_to(dir / "copy.db");
  {
    Database copy(dir / "copy.db");
    EXPECT_EQ(copy.read([](SQLite::Database& c) {
      return c.execAndGet("SELECT COUNT(*) FROM audit_log").getInt();
    }),
              1);
  }
  EXPECT_THROW(db.backup_to(dir / "copy.db"), StorageError);
}

}  // namespace
}  // namespace patrol::storage
