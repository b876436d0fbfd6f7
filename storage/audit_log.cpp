#include "storage/audit_log.hpp"

#include <SQLiteCpp/Statement.h>

#include <limits>

namespace patrol::storage {

void AuditLog::append(SQLite::Database& tx, const AuditEntry& entry) {
  SQLite::Statement q(tx,
                      "INSERT INTO audit_log(at, actor, action, target, detail_json) "
                      "VALUES (?, ?, ?, ?, ?)");
  q.bind(1, entry.at);
  q.bind(2, entry.actor);
  q.bind(3, entry.action);
  q.bind(4, entry.target);
  q.bind(5, entry.detail.is_null() ? std::string("{}") : entry.detail.dump());
  q.exec();
}

void AuditLog::append(const AuditEntry& entry) {
  db_.write([&](SQLite::Database& tx) { append(tx, entry); });
}

std::vector<AuditEntry> AuditLog::list(int limit, std::optional<std::int64_t> before) {
  return db_.read([&](SQLite::Database& c) {
    SQLite::Statement q(c,
                        "SELECT id, at, actor, action, target, detail_json FROM audit_log "
                        "WHERE id < ? ORDER BY id DESC LIMIT ?");
    q.bind(1, before.value_or(std::numeric_limits<std::int64_t>::max()));
    q.bind(2, limit);
    std::vector<AuditEntry> out;
    while (q.executeStep()) {
      out.push_back({q.getColumn(0).getInt64(), q.getColumn(1).getDouble(),
                     q.getColumn(2).getString(), q.getColumn(3).getString(),
                     q.getColumn(4).getString(),
                     nlohmann::json::parse(q.getColumn(5).getString())});
    }
    return out;
  });
}

}  // namespace patrol::storage
