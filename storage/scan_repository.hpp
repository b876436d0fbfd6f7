#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "storage/database.hpp"

namespace patrol::storage {

enum class ScanKind { kLaser, kRgbd };
const char* to_string(ScanKind kind);

/// A raw scan as recorded (sweeps and images, or an RGB-D frame), kept so a detection can
/// be re-run with other parameters. `raw` is the caller's serialised form, stored in the
/// database itself: a crash can never leave a row pointing at a missing file.
struct ScanRecord {
  std::int64_t id = 0;
  ScanKind kind = ScanKind::kLaser;
  double created_at = 0.0;
  std::string odometry_json;                  ///< T_odom_robot at the stop
  std::optional<std::string> true_pose_json;  ///< ground truth, in simulation
  std::vector<std::uint8_t> raw;
};

class ScanRepository {
 public:
  explicit ScanRepository(Database& db) : db_(db) {}

  /// Stores `scan` (its id is ignored) and returns the new id.
  std::int64_t insert(const ScanRecord& scan);
  std::optional<ScanRecord> find(std::int64_t id);
  /// Bytes of the raw payload without reading it.
  std::optional<std::int64_t> raw_bytes(std::int64_t id);

 private:
  Database& db_;
};

}  // namespace patrol::storage
