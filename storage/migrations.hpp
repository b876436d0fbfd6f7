#pragma once

#include <SQLiteCpp/Database.h>

#include <span>
#include <string_view>

namespace patrol::storage {

/// One forward step of the schema: `sql` takes a database at `version - 1` to `version`.
struct Migration {
  int version;
  std::string_view description;
  std::string_view sql;
};

/// Every migration in order; the last one's version is the schema this build writes.
std::span<const Migration> migrations();
int latest_schema_version();

/// Applies the migrations after the database's user_version, each in its own
/// BEGIN IMMEDIATE transaction with the version bump, so a crash mid-way leaves a
/// database at a well-defined earlier version. `up_to` stops early (tests use it to
/// make databases of every earlier version). Refuses a newer database untouched.
void migrate(SQLite::Database& db, int up_to = latest_schema_version());

}  // namespace patrol::storage
