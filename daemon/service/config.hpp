#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "api/limits.hpp"
#include "daemon/webhooks/dispatcher.hpp"
#include "hardware/acquisition/stop_acquisition.hpp"
#include "storage/retention.hpp"

namespace patrol::daemon {

/// A configuration file or command line that cannot be used; the message names the file,
/// the key and what is wrong with it.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where the dashboard is when the configuration does not say: the installed copy
/// (<datadir>/patrold/web) when it holds an index.html, else this build's staged copy,
/// else none (the API alone is served).
std::optional<std::filesystem::path> default_web_root();
/// The simulated lab: the installed scene (`<datadir>/patrold/scenes/paper_lab.json`) when
/// it exists, else the source tree's, so the daemon finds it whatever its working folder.
std::filesystem::path default_sim_scene();

/// Everything patrold can be told, with the defaults it runs with when no file is given.
/// docs/configuration.md documents every key; a test checks that it names each one.
struct Config {
  // --- where
  std::string listen_host = "127.0.0.1";
  std::uint16_t listen_port = 8080;
  /// State directory: database, backups. Default ./var, or systemd's $STATE_DIRECTORY.
  std::filesystem::path state_dir = "var";
  std::string database_file = "patrol.db";  ///< relative to state_dir unless absolute
  int database_readers = 4;
  int database_busy_timeout_ms = 5000;
  /// What the database lets go of as patrols accumulate (database.retention_days,
  /// max_bytes, min_free_bytes), applied before and after storing every patrol stop.
  storage::RetentionPolicy retention;

  // --- hardware
  std::string hardware_mode = "sim";  ///< "sim" (simulated devices) or "devices" (real)
  std::filesystem::path sim_scene = default_sim_scene();
  /// The scene variant the simulated world starts in ("reference", "changed", ...);
  /// PUT /api/v1/sim/world switches it while the daemon runs.
  std::string sim_variant = "reference";
  std::uint64_t sim_seed = 1;  ///< seed of the simulated sensor noise and odometry drift
  /// How a stop is recorded, in both modes (hardware.acquisition.*; the paper's Sec. VI-B).
  AcquisitionParams acquisition;

  // --- hardware.mode: devices (docs/configuration.md, "Real devices")
  std::string laser_device = "/dev/ttyUSB0";  ///< the SICK LMS 200's serial port
  unsigned laser_baud = 500000;               ///< session rate: 9600, 19200, 38400 or 500000
  int laser_fov_deg = 100;                    ///< 100 or 180
  double laser_resolution_deg = 0.25;         ///< 0.25 (100 deg only), 0.5 or 1
  std::string pantilt_driver = "ptu";         ///< "ptu" (FLIR / DP) or "powercube" (Amtec)
  std::string pantilt_device = "/dev/ttyUSB1";
  unsigned pantilt_baud = 9600;
  /// OpenCV source ("v4l2:0", "v4l2:/dev/video0", "gstreamer:...", "rtsp://...",
  /// "ffmpeg:...", "images:/dir/img_%04d.png"); "" = no camera (spatial only).
  std::string camera_source = "v4l2:0";
  int camera_settle_frames = 2;
  /// The rig's calibration (a calibration JSON or a dataset.json); none: the built-in
  /// default (core/scan/calibration.hpp, the simulated rig's mounting).
  std::optional<std::filesystem::path> calibration_file;
  std::chrono::milliseconds hardware_poll{1000};  ///< idle probe / reconnection period

  // --- api
  int io_threads = 2;
  api::Limits limits;
  /// Without tokens, loopback clients act as admin: only in simulation on a loopback
  /// listen address, and the log says so at start.
  bool allow_anonymous_loopback = true;
  std::optional<std::filesystem::path> web_root = default_web_root();  ///< "" in a file: none
  std::optional<std::filesystem::path> tls_certificate;
  std::optional<std::filesystem::path> tls_key;

  // --- jobs
  int job_workers = 1;
  std::size_t job_queue = 8;
  int job_retry_after_s = 5;
  std::chrono::milliseconds shutdown_grace{10'000};

  // --- webhooks
  std::vector<std::string> webhook_allowed_hosts;
  std::vector<std::string> webhook_allowed_networks;
  bool webhook_allow_loopback = false;
  webhooks::DispatcherParams dispatcher;

  // --- logging
  std::string log_level = "info";

  /// state_dir / database_file, unless database_file is absolute.
  std::filesystem::path database_path() const;
  bool listen_is_loopback() const;
};

/// Reads a YAML file over the defaults. Unknown keys, wrong types and out-of-range
/// values are ConfigErrors naming the file, line and key.
Config load_config(const std::filesystem::path& file);
/// The same from YAML text (`origin` names it in errors).
Config parse_config(const std::string& yaml, const std::string& origin);

/// "HOST:PORT", "[v6]:PORT" or ":PORT"; ConfigError otherwise.
void parse_listen(const std::string& text, Config& config);

/// Every key the file may hold, dotted ("api.max_body_bytes"), for docs and tests.
std::vector<std::string> config_keys();

}  // namespace patrol::daemon
