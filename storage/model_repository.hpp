#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/model/reference_model.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/visibility/visibility_map.hpp"
#include "storage/database.hpp"
#include "storage/page.hpp"

namespace patrol::storage {

enum class ModelStatus { kRecording, kBuilding, kReady, kFailed };
const char* to_string(ModelStatus status);

struct ModelRecord {
  std::int64_t id = 0;
  std::string name;
  ModelStatus status = ModelStatus::kRecording;
  std::string params_json = "{}";  ///< the build parameters, as the caller chose them
  double created_at = 0.0;
  double updated_at = 0.0;
  std::optional<Eigen::AlignedBox3d> bounds;  ///< model frame, metres; once built
  std::optional<std::string> error;           ///< why the build failed
};

/// One reference scan of a model (Sec. III): where it was taken in the model frame and
/// what registration matches against. The payloads are the caller's serialised forms;
/// storage keeps them byte for byte.
struct ReferenceScanRecord {
  int seq = 0;                          ///< position in the tour, from 0
  std::optional<std::int64_t> scan_id;  ///< the raw scan in `scans`, when kept
  std::string pose_json;                ///< T_model_robot
  std::string sensor_origin_json;       ///< laser origins in the model frame
  std::vector<std::uint8_t> record;     ///< serialise_model_scan: info, features, kept cloud
};

/// The part of a model read for one region, and what reading it cost.
struct NdtRegion {
  ColourNdt ndt;
  std::size_t tiles_read = 0;
  std::size_t bytes_read = 0;  ///< serialised tile bytes fetched from the database
};

/// Tiling of the stored NDT: the model is cut into square columns of `tile_size_m` in x
/// and y, each tile a self-contained serialised ColourNdt with its bounds in an R*Tree,
/// so the region around one pose is read without reading the whole model.
struct ModelStoreParams {
  double tile_size_m = 4.0;  ///< edge of a tile in x and y, metres; rounded to whole cells
};

class ModelRepository {
 public:
  explicit ModelRepository(Database& db) : db_(db) {}

  /// A new model in state `recording`. A name already taken is a StorageError
  /// (kConstraint) naming it.
  ModelRecord create(const std::string& name, const std::string& params_json, double now);

  std::optional<ModelRecord> find(std::int64_t id);
  std::optional<ModelRecord> find_by_name(const std::string& name);
  /// Newest first.
  Page<ModelRecord> list(int limit, std::optional<std::int64_t> cursor);

  /// recording -> building -> ready | failed; `error` says why a build failed.
  void set_status(std::int64_t id, ModelStatus status, const std::optional<std::string>& error,
                  double now);

  /// Stores a built model in one transaction: its NDT tiles and their bounds, the
  /// visibility bytes, the settings bytes (serialise_settings), the reference scans, the
  /// bounds, and state `ready`. Any earlier content of the model is replaced. Throws
  /// StorageError kNotFound for an unknown id.
  void store_built(std::int64_t id, const ColourNdt& ndt, std::span<const std::uint8_t> visibility,
                   std::span<const std::uint8_t> settings,
                   const std::vector<ReferenceScanRecord>& reference_scans, double now,
                   const ModelStoreParams& params = {});

  /// store_built for a whole reference model and its visibility map; `raw_scan_ids[k]` is
  /// the stored raw scan reference scan k came from (its images are the reference views
  /// of the evidence), nullopt where none was kept. Throws std::invalid_argument when
  /// the counts differ.
  void store_model(std::int64_t id, const ReferenceModel& model, const VisibilityMap& visibility,
                   std::span<const std::optional<std::int64_t>> raw_scan_ids, double now,
                   const ModelStoreParams& params = {});
  /// The model store_model was given, equal to it. StorageError kNotFound for an unknown or
  /// unbuilt model and for one stored by store_built without settings; kCorrupt when the
  /// stored bytes do not parse.
  ReferenceModel load_model(std::int64_t id);

  /// The whole NDT, equal to what store_built was given.
  ColourNdt load_ndt(std::int64_t id);
  /// The Gaussians of every tile that intersects `region` grown by one cell (so that a
  /// query with neighbour candidates inside `region` scores as on the whole model).
  NdtRegion load_ndt_region(std::int64_t id, const Eigen::AlignedBox3f& region);
  /// The visibility bytes; nullopt before the model is built.
  std::optional<std::vector<std::uint8_t>> load_visibility(std::int64_t id);
  /// In tour order.
  std::vector<ReferenceScanRecord> reference_scans(std::int64_t id);

  /// Deletes the model and everything that belongs to it (tiles, reference scan records,
  /// patrols, detections, alarms) in one transaction; raw scans and events stay.
  void remove(std::int64_t id);

 private:
  Database& db_;
};

nlohmann::json to_json(const ModelRecord& model);

}  // namespace patrol::storage
