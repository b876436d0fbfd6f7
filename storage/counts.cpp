#include "storage/counts.hpp"

#include <SQLiteCpp/Statement.h>

namespace patrol::storage {

Counts read_counts(Database& db) {
  return db.read([](SQLite::Database& c) {
    Counts out;
    SQLite::Statement alarms(c, "SELECT state, COUNT(*) FROM alarms GROUP BY state");
    while (alarms.executeStep()) {
      const std::string state = alarms.getColumn(0).getString();
      const std::int64_t n = alarms.getColumn(1).getInt64();
      if (state == "open") out.alarms_open = n;
      if (state == "acknowledged") out.alarms_acknowledged = n;
      if (state == "resolved") out.alarms_resolved = n;
    }
    SQLite::Statement outbox(c,
                             "SELECT COUNT(*), COALESCE(SUM(attempts > 0), 0) FROM outbox "
                             "WHERE delivered_at IS NULL");
    if (outbox.executeStep()) {
      out.deliveries_pending = outbox.getColumn(0).getInt64();
      out.deliveries_failing = outbox.getColumn(1).getInt64();
    }
    out.last_event_seq = c.execAndGet("SELECT COALESCE(MAX(seq), 0) FROM events").getInt64();
    return out;
  });
}

}  // namespace patrol::storage
