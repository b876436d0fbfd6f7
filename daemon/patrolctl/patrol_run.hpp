#pragma once

// A patrol run over recorded data: every scan registered against the model with no pose
// estimate, detected, the regions fused; the outputs an operator looks at written to a
// directory. `patrolctl detect` is this; `patrolctl eval` adds the ground truth.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/detection/change_detector.hpp"
#include "core/detection/fusion.hpp"
#include "core/model/reference_model.hpp"
#include "core/scan/colourise.hpp"
#include "core/visibility/visibility_map.hpp"
#include "hardware/dataset/dataset.hpp"

namespace patrol::cli {

struct PatrolRunOptions {
  /// How the patrol scans are coloured (the tour's model was coloured by `model build`).
  ColouriseParams colourise;
  DetectionParams detection;
  FusionParams fusion;
  VisibilityParams visibility;
  FreeSpaceParams free_space;
  RegistrationParams registration;
  /// Build and use the visibility map (unknown points, disappeared surfaces). Off: the
  /// paper's detection.
  bool use_visibility = true;
  /// With the visibility map, also the free space of the reference rays (FreeSpace).
  bool use_free_space = true;
  /// Write the per-scan difference clouds and crops (the fused report and map always).
  bool per_scan_outputs = true;
  /// A file of registered poses to reuse and extend (empty: none). Registration is most
  /// of a patrol run's time; `patrolctl eval --reuse-poses` keeps the poses here so that
  /// re-runs of detection and fusion take a minute. The file is used only when its
  /// `key` equals registration_cache_key, which the caller derives from everything the
  /// poses depend on (model bytes, patrol recording, registration options).
  std::filesystem::path registration_cache;
  std::string registration_cache_key;
};

/// Called for every scan after its detection (null when localisation failed), before its
/// points are dropped: `patrolctl eval` scores the points against the ground truth here.
using ScanHook =
    std::function<void(const Scan& scan, const ModelRegistration& r, const ScanDetection* d)>;

struct PatrolRun {
  /// Per scan, as `patrolctl register --json` writes them (plus detection counts).
  nlohmann::json registration_scans = nlohmann::json::array();
  nlohmann::json detection_scans = nlohmann::json::array();
  std::size_t trusted = 0;
  FusionResult fusion;
  /// Seconds per stage (totals and per-scan means) and bytes.
  nlohmann::json timing = nlohmann::json::object();
  std::size_t visibility_bytes = 0;
};

/// Runs the patrol `patrol` against `model`; `tour` (may be null) supplies the reference
/// images for evidence crops. Writes into `out` (created): report.json, map.png,
/// regions/region_N_{current,reference}.png and, with per_scan_outputs,
/// scans/ID/difference.ply, scans/ID/region_N_{current,reference}.png.
PatrolRun run_patrol(const ReferenceModel& model, const DatasetReader& patrol,
                     const DatasetReader* tour, const PatrolRunOptions& options,
                     const std::filesystem::path& out, const ScanHook& hook = nullptr);

/// One registered scan as `patrolctl register --json` writes it: scan, reference_scan,
/// trusted, reason, evidence, and, where the scan has a true pose, the errors (else null).
nlohmann::json registration_scan_json(const ReferenceModel& model, const std::string& id,
                                      const ModelRegistration& r,
                                      const std::optional<Transform>& T_world_true);
/// The one-line report of a registration_scan_json.
std::string registration_line(const nlohmann::json& scan);
/// The "summary" of `patrolctl register --json` over registration_scan_json entries:
/// trusted/total, median and worst errors over the trusted scans with true poses.
nlohmann::json registration_summary_json(const nlohmann::json& scans, double seconds_per_scan,
                                         std::string_view estimator);
/// The one-line report of a registration_summary_json.
std::string registration_summary_line(const nlohmann::json& summary);

/// CPU time of the calling thread, seconds.
double thread_cpu_s();

/// Peak resident memory of this process so far, bytes.
std::size_t peak_memory_bytes();

}  // namespace patrol::cli
