#pragma once

#include <cstdint>

#include "storage/database.hpp"

namespace patrol::storage {

/// Figures the daemon reports in /status and /metrics, read in one snapshot.
struct Counts {
  std::int64_t alarms_open = 0;
  std::int64_t alarms_acknowledged = 0;
  std::int64_t alarms_resolved = 0;
  std::int64_t deliveries_pending = 0;  ///< outbox rows not yet delivered
  std::int64_t deliveries_failing = 0;  ///< of those, rows whose last attempt failed
  std::int64_t last_event_seq = 0;
};

Counts read_counts(Database& db);

}  // namespace patrol::storage
