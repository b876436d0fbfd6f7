#include "storage/event_log.hpp"

#include <SQLiteCpp/Statement.h>

#include <sstream>

namespace patrol::storage {

bool event_filter_matches(const std::string& filter, const std::string& type) {
  std::istringstream parts(filter);
  std::string pattern;
  while (std::getline(parts, pattern, ',')) {
    if (pattern == "*" || pattern == type) return true;
    if (pattern.size() > 1 && pattern.ends_with(".*") &&
        type.starts_with(pattern.substr(0, pattern.size() - 1))) {
      return true;
    }
  }
  return false;
}

Event EventLog::append(SQLite::Database& tx, const std::string& type, const nlohmann::json& payload,
                       double now) {
  SQLite::Statement insert(tx,
                           "INSERT INTO events(type, payload_json, created_at) VALUES (?, ?, ?)");
  insert.bind(1, type);
  insert.bind(2, payload.dump());
  insert.bind(3, now);
  insert.exec();
  Event e{tx.getLastInsertRowid(), type, payload, now};

  SQLite::Statement hooks(tx, "SELECT id, event_types FROM webhooks WHERE active = 1");
  SQLite::Statement queue(
      tx, "INSERT INTO outbox(webhook_id, event_seq, next_attempt_at) VALUES (?, ?, ?)");
  while (hooks.executeStep()) {
    if (!event_filter_matches(hooks.getColumn(1).getString(), type)) continue;
    queue.bind(1, hooks.getColumn(0).getInt64());
    queue.bind(2, e.seq);
    queue.bind(3, now);
    queue.exec();
    queue.reset();
  }
  return e;
}

Event EventLog::append(const std::string& type, const nlohmann::json& payload, double now) {
  return db_.write([&](SQLite::Database& tx) { return append(tx, type, payload, now); });
}

std::vector<Event> EventLog::since(std::int64_t since, int limit) {
  return db_.read([&](SQLite::Database& c) {
    SQLite::Statement q(c,
                        "SELECT seq, type, payload_json, created_at FROM events "
                        "WHERE seq > ? ORDER BY seq LIMIT ?");
    q.bind(1, since);
    q.bind(2, limit);
    std::vector<Event> out;
    while (q.executeStep()) {
      out.push_back({q.getColumn(0).getInt64(), q.getColumn(1).getString(),
                     nlohmann::json::parse(q.getColumn(2).getString()),
                     q.getColumn(3).getDouble()});
    }
    return out;
  });
}

std::int64_t EventLog::last_seq() {
  return db_.read([](SQLite::Database& c) {
    return c.execAndGet("SELECT COALESCE(MAX(seq), 0) FROM events").getInt64();
  });
}

}  // namespace patrol::storage
