#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storage/database.hpp"
#include "storage/event_log.hpp"

namespace patrol::storage {

struct Webhook {
  std::int64_t id = 0;
  std::string url;
  std::string secret;                   ///< Standard Webhooks signing secret
  std::string event_types = "alarm.*";  ///< comma-separated filters, see event_filter_matches
  double created_at = 0.0;
  bool active = true;
};

/// A delivery the outbox still owes (or has made), with what it needs to send it.
struct Delivery {  // NOLINT(bugprone-exception-escape): as Event (event_log.hpp)
  std::int64_t id = 0;
  std::int64_t webhook_id = 0;
  std::string url;
  std::string secret;
  Event event;
  int attempts = 0;
  double next_attempt_at = 0.0;
  std::optional<std::string> last_error;
  std::optional<int> last_status;
  std::optional<double> delivered_at;
};

/// Subscriptions and the durable outbox: a delivery row is written with its event
/// (EventLog::append) and removed from `due` only by `mark_delivered`, so every event
/// is delivered at least once across crashes and restarts.
class WebhookRepository {
 public:
  explicit WebhookRepository(Database& db) : db_(db) {}

  Webhook create(const Webhook& hook, double now);
  std::optional<Webhook> find(std::int64_t id);
  std::vector<Webhook> list();
  /// Removes the subscription and what it still owed; false when there was none.
  bool remove(std::int64_t id);

  /// Deliveries not yet made whose next attempt is due at `now`, oldest first.
  std::vector<Delivery> due(double now, int limit);
  /// The newest deliveries of one webhook, for GET /webhooks/{id}.
  std::vector<Delivery> recent(std::int64_t webhook_id, int limit);
  void mark_delivered(std::int64_t delivery_id, int status, double now);
  /// Records a failed attempt and when to try again.
  void mark_failed(std::int64_t delivery_id, const std::string& error, std::optional<int> status,
                   double next_attempt_at);
  /// The soonest next attempt among undelivered rows, so a dispatcher can sleep till then.
  std::optional<double> next_due();

 private:
  Database& db_;
};

}  // namespace patrol::storage
