#pragma once

#include <SQLiteCpp/Database.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/database.hpp"

namespace patrol::storage {

/// One event as the websocket stream and the webhooks carry it.
// The implicit move is noexcept (nlohmann::json's is); clang-tidy flags the copy that a
// coroutine's by-value parameter (WebhookDispatcher::deliver) may make.
struct Event {           // NOLINT(bugprone-exception-escape)
  std::int64_t seq = 0;  ///< strictly increasing; clients resume with ?since=seq
  std::string type;      ///< "alarm.raised", "job.progress", ...
  nlohmann::json payload;
  double created_at = 0.0;
};

/// The durable event stream. Appending happens inside the caller's write transaction,
/// so an event exists exactly when the state change it announces committed; webhook
/// deliveries for it are queued in the same transaction.
class EventLog {
 public:
  explicit EventLog(Database& db) : db_(db) {}

  /// Appends an event and one outbox row per active webhook whose filter matches.
  static Event append(SQLite::Database& tx, const std::string& type, const nlohmann::json& payload,
                      double now);
  Event append(const std::string& type, const nlohmann::json& payload, double now);

  /// Events with seq > `since`, oldest first, at most `limit`.
  std::vector<Event> since(std::int64_t since, int limit);
  /// The newest sequence number (0 when empty).
  std::int64_t last_seq();

 private:
  Database& db_;
};

/// True when a webhook's filter ("alarm.*", "alarm.raised,hardware.fault", "*") takes `type`.
bool event_filter_matches(const std::string& filter, const std::string& type);

}  // namespace patrol::storage
