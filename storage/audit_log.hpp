#pragma once

#include <SQLiteCpp/Database.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "storage/database.hpp"

namespace patrol::storage {

struct AuditEntry {
  std::int64_t id = 0;
  double at = 0.0;
  std::string actor;   ///< token name of the operator
  std::string action;  ///< "alarm.acknowledge", "token.create", ...
  std::string target;  ///< "alarm/12"
  nlohmann::json detail;
};

/// Who did what to which thing: operator actions are appended inside the transaction
/// of the action itself, so an action without its audit row cannot exist.
class AuditLog {
 public:
  explicit AuditLog(Database& db) : db_(db) {}

  static void append(SQLite::Database& tx, const AuditEntry& entry);
  void append(const AuditEntry& entry);
  /// Newest first, `before` an id for paging.
  std::vector<AuditEntry> list(int limit, std::optional<std::int64_t> before = std::nullopt);

 private:
  Database& db_;
};

}  // namespace patrol::storage
