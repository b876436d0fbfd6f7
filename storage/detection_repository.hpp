#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "storage/database.hpp"
#include "storage/page.hpp"

namespace patrol::storage {

enum class PatrolState { kRunning, kFinished, kFailed };
const char* to_string(PatrolState state);

struct PatrolRecord {
  std::int64_t id = 0;
  std::int64_t model_id = 0;
  PatrolState state = PatrolState::kRunning;
  double created_at = 0.0;
  std::optional<double> finished_at;
};

/// What came of one patrol scan: changes detected, or no trustworthy registration (which
/// must never produce change alarms), or an error.
enum class DetectionOutcome { kDetected, kLocalisationFailed, kFailed };
const char* to_string(DetectionOutcome outcome);

/// One change region of a detection with its image evidence (PNG bytes, may be empty).
struct RegionRecord {
  std::int64_t id = 0;
  std::string kind;         ///< appeared, disappeared, colour
  std::string region_json;  ///< centroid, box, size, counts, scores
  std::vector<std::uint8_t> current_crop;
  std::vector<std::uint8_t> reference_crop;
};

struct DetectionRecord {
  std::int64_t id = 0;
  std::optional<std::int64_t> scan_id;
  std::int64_t model_id = 0;
  std::optional<std::int64_t> patrol_id;
  DetectionOutcome outcome = DetectionOutcome::kDetected;
  std::string registration_json;  ///< evidence and verdict of the registration
  std::string timings_json = "{}";
  double created_at = 0.0;
  std::vector<std::uint8_t> cloud;  ///< the difference cloud, binary PLY; may be empty
  /// Read back: whether a cloud is stored (none for a stop not localised, or once the
  /// retention policy let it go).
  bool has_cloud = false;
};

class DetectionRepository {
 public:
  explicit DetectionRepository(Database& db) : db_(db) {}

  PatrolRecord start_patrol(std::int64_t model_id, double now);
  std::optional<PatrolRecord> find_patrol(std::int64_t id);
  /// Patrols newest first, `limit` per page from below `cursor` (an id), optionally only
  /// those in `state`.
  Page<PatrolRecord> list_patrols(int limit, std::optional<std::int64_t> cursor,
                                  std::optional<PatrolState> state = std::nullopt);
  /// running -> finished or failed.
  PatrolRecord end_patrol(std::int64_t id, PatrolState state, double now);

  /// Stores a detection and its regions in one transaction, with a detection.finished
  /// event; the ids of the new rows are filled in on the returned copy.
  DetectionRecord insert(DetectionRecord detection, std::vector<RegionRecord>& regions);

  /// Without the cloud and crops (see cloud(), region_crops()).
  std::optional<DetectionRecord> find(std::int64_t id);
  std::vector<DetectionRecord> of_patrol(std::int64_t patrol_id);
  std::optional<std::vector<std::uint8_t>> cloud(std::int64_t detection_id);
  /// Without crops.
  std::vector<RegionRecord> regions(std::int64_t detection_id);
  std::optional<RegionRecord> region(std::int64_t region_id);

 private:
  Database& db_;
};

nlohmann::json to_json(const DetectionRecord& detection);

}  // namespace patrol::storage
