#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/detection/oriented_box.hpp"
#include "storage/database.hpp"
#include "storage/event_log.hpp"
#include "storage/page.hpp"

namespace patrol::storage {

enum class AlarmState { kOpen, kAcknowledged, kResolved };
const char* to_string(AlarmState state);

struct Alarm {
  std::int64_t id = 0;
  std::int64_t model_id = 0;
  std::optional<std::int64_t> patrol_id;
  std::optional<std::int64_t> region_id;
  std::string kind;                                    ///< appeared, disappeared, colour
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();  ///< model frame, metres
  double size_m = 0.0;                                 ///< largest extent of the region, metres
  double score = 0.0;  ///< mean difference score of the region, 0..1
  AlarmState state = AlarmState::kOpen;
  double raised_at = 0.0;
  std::optional<std::string> acknowledged_by;
  std::optional<double> acknowledged_at;
  std::optional<std::string> resolved_by;
  std::optional<double> resolved_at;
  std::optional<std::string> note;
  /// The oriented box of its region (model frame), read from the region when the alarm
  /// has one; not stored with the alarm.
  std::optional<OrientedBox> box;
};

struct RaiseResult {
  Alarm alarm;                 ///< the new alarm, or the open one it duplicates
  bool raised = false;         ///< false when an open alarm of that kind already covers the place
  std::optional<Event> event;  ///< the alarm.raised event, when raised
};

class AlarmRepository {
 public:
  explicit AlarmRepository(Database& db) : db_(db) {}

  /// Raises an alarm unless an open one of the same model and kind has its centroid
  /// within `same_place_m`; the alarm, its alarm.raised event and the webhook outbox
  /// rows commit together or not at all.
  RaiseResult raise(const Alarm& alarm, double same_place_m, double now);

  /// open -> acknowledged, with who, when and a note; audited, announced.
  Alarm acknowledge(std::int64_t id, const std::string& actor, const std::string& note, double now);
  /// open or acknowledged -> resolved.
  Alarm resolve(std::int64_t id, const std::string& actor, const std::string& note, double now);

  std::optional<Alarm> find(std::int64_t id);
  Page<Alarm> list(std::optional<AlarmState> state, int limit, std::optional<std::int64_t> cursor);

 private:
  Alarm transition(std::int64_t id, AlarmState to, const std::string& actor,
                   const std::string& note, double now);
  Database& db_;
};

nlohmann::json to_json(const Alarm& alarm);

}  // namespace patrol::storage
