#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/scan/calibration.hpp"
#include "core/scan/raw_scan.hpp"

namespace patrol {

/// A dataset that cannot be read: names the file and the field of the first problem.
/// what() reads "<file>: <field>: <problem>".
class DatasetError : public std::runtime_error {
 public:
  DatasetError(std::filesystem::path file, std::string field, const std::string& problem);
  const std::filesystem::path& file() const { return file_; }
  const std::string& field() const { return field_; }

 private:
  std::filesystem::path file_;
  std::string field_;
};

/// Dataset-wide facts (docs/dataset-format.md).
struct DatasetInfo {
  int version = 1;
  std::string source;  ///< free text: how the data was made (rig, scene, variant, route)
  Calibration calibration;
  /// Ground truth in simulation: object id -> object name; empty for real recordings.
  std::map<std::int32_t, std::string> object_names;
};

inline constexpr int kDatasetVersion = 1;

/// A rig's calibration from a JSON file: either the `calibration` object of
/// docs/dataset-format.md on its own, or a whole dataset.json (its `calibration` field is
/// taken), so a recording's calibration can configure the rig that made it. Throws
/// DatasetError naming the file and the field.
Calibration read_calibration_file(const std::filesystem::path& file);

/// Writes a dataset scan by scan, so a long recording is usable up to its last scan.
/// Throws DatasetError when a file cannot be written.
class DatasetWriter {
 public:
  /// Creates `dir` (it must not hold a dataset already) and writes dataset.json.
  DatasetWriter(std::filesystem::path dir, DatasetInfo info);
  /// Writes one scan under scans/<id>/ (id = raw.id, or a running number when empty)
  /// and lists it in dataset.json.
  void add(const RawScan& raw);
  std::size_t size() const { return scan_ids_.size(); }

 private:
  void write_index() const;
  std::filesystem::path dir_;
  DatasetInfo info_;
  std::vector<std::string> scan_ids_;
};

/// Reads a dataset; the constructor validates dataset.json, read() validates one scan
/// completely (every JSON field, every sweep file's header and checksum, every image).
class DatasetReader {
 public:
  explicit DatasetReader(std::filesystem::path dir);
  const DatasetInfo& info() const { return info_; }
  std::size_t size() const { return scan_ids_.size(); }
  const std::vector<std::string>& scan_ids() const { return scan_ids_; }
  /// The k-th scan (0-based, in recording order).
  RawScan read(std::size_t k) const;

 private:
  std::filesystem::path dir_;
  DatasetInfo info_;
  std::vector<std::string> scan_ids_;
};

/// How to import a folder of RGB-D frames (see import_rgbd_folder).
struct RgbdImportOptions {
  PinholeCamera camera;               ///< intrinsics of the colour and depth images
  double depth_units_per_m = 1000.0;  ///< raw depth value of 1 m
};

/// Imports a folder `in` laid out as color/N.png, depth/N.{png,pgm} (16-bit, aligned),
/// N = 1, 2, ..., and optionally pose.txt (one line per frame "tx ty tz qx qy qz qw",
/// camera to world), as a dataset of RGB-D scans in `out`. The camera is the robot:
/// T_robot_camera turns the optical frame into x forward, z up; a frame's pose becomes
/// its odometry (it is no ground truth). Returns the number of frames.
std::size_t import_rgbd_folder(const std::filesystem::path& in, const std::filesystem::path& out,
                               const RgbdImportOptions& options);

}  // namespace patrol
