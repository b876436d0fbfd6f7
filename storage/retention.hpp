#pragma once

#include <cstdint>

#include "storage/database.hpp"

namespace patrol::storage {

/// What the database lets go of, so that a robot patrolling for years never fills its
/// disk: the bulk of each patrol stop, about 20 MB of raw scan, 5 MB of difference cloud
/// and the image crops of regions that raised no alarm. Always kept: models with their
/// reference scans, the scans of a tour still being taught, the stops of a patrol still
/// running (but not of one abandoned: no stop for max_age_days, nor below the floor of free
/// space with all else gone), detections' records and regions, alarms with their evidence,
/// the audit log and events still owed to a webhook.
struct RetentionPolicy {
  /// Patrol stops older than this many days lose their bulk, and events older than it
  /// (delivered to every webhook) and jobs that ended before it are deleted; 0 keeps them
  /// however old.
  double max_age_days = 30.0;
  /// Past this many bytes of data in the database file, the oldest patrol stops lose
  /// their bulk first, whatever their age; 0: no cap.
  std::int64_t max_bytes = 0;
  /// Below this much room for the database (free space on its file system plus the
  /// pages free inside the file, which new rows reuse), the same; 0: no floor.
  std::int64_t min_free_bytes = std::int64_t{1} << 30;
};

/// Bytes of the database file that hold data, and bytes free inside it.
struct DatabaseSpace {
  std::int64_t in_use = 0;
  std::int64_t free_pages = 0;
};
DatabaseSpace database_space(Database& db);

struct PruneReport {
  std::int64_t scans_deleted = 0;   ///< raw patrol scans
  std::int64_t clouds_dropped = 0;  ///< detections' difference clouds
  std::int64_t crops_dropped = 0;   ///< regions whose image crops went
  std::int64_t events_deleted = 0;
  std::int64_t jobs_deleted = 0;  ///< ended jobs, but for a model tour's acquisitions
  std::int64_t bytes_in_use_before = 0;
  std::int64_t bytes_in_use_after = 0;
  /// The cap or the floor still fails with nothing left to let go of: what remains is
  /// what the policy always keeps.
  bool short_of_space = false;
};

/// Applies `policy` at time `now` (seconds since the epoch), in short write transactions
/// so that other writers wait little.
PruneReport prune(Database& db, const RetentionPolicy& policy, double now);

}  // namespace patrol::storage
