#include "daemon/service/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <boost/asio/ip/address.hpp>
#include <charconv>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>

namespace patrol::daemon {
namespace {

using Setter = std::function<void(const YAML::Node&, Config&, const std::string& where)>;

std::string where_of(const std::string& origin, const YAML::Node& node, const std::string& key) {
  const auto mark = node.Mark();
  std::string w = origin;
  if (mark.line >= 0) w += ":" + std::to_string(mark.line + 1);
  return w + ": " + key;
}

template <typename T>
T scalar(const YAML::Node& node, const std::string& where, const char* what) {
  if (!node.IsScalar()) throw ConfigError(where + ": must be " + what);
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    throw ConfigError(where + ": '" + node.Scalar() + "' is not " + what);
  }
}

template <typename T>
Setter integer(T Config::*field, long long min, long long max) {
  return [field, min, max](const YAML::Node& n, Config& c, const std::string& where) {
    const auto v = scalar<long long>(n, where, "a whole number");
    if (v < min || v > max) {
      throw ConfigError(where + ": " + std::to_string(v) + " is outside " + std::to_string(min) +
                        ".." + std::to_string(max));
    }
    c.*field = static_cast<T>(v);
  };
}

/// A limit inside Config::limits or Config::dispatcher, through an accessor.
template <typename Get>
Setter integer_at(Get get, long long min, long long max) {
  return [get, min, max](const YAML::Node& n, Config& c, const std::string& where) {
    const auto v = scalar<long long>(n, where, "a whole number");
    if (v < min || v > max) {
      throw ConfigError(where + ": " + std::to_string(v) + " is outside " + std::to_string(min) +
                        ".." + std::to_string(max));
    }
    get(c, v);
  };
}

template <typename Get>
Setter number_at(Get get, double min, double max) {
  return [get, min, max](const YAML::Node& n, Config& c, const std::string& where) {
    const auto v = scalar<double>(n, where, "a number");
    if (!(v >= min && v <= max)) {
      throw ConfigError(where + ": " + std::to_string(v) + " is outside " + std::to_string(min) +
                        ".." + std::to_string(max));
    }
    get(c, v);
  };
}

Setter boolean(bool Config::*field) {
  return [field](const YAML::Node& n, Config& c, const std::string& where) {
    c.*field = scalar<bool>(n, where, "true or false");
  };
}

Setter path(std::filesystem::path Config::*field) {
  return [field](const YAML::Node& n, Config& c, const std::string& where) {
    c.*field = scalar<std::string>(n, where, "a path");
  };
}

Setter optional_path(std::optional<std::filesystem::path> Config::*field) {
  return [field](const YAML::Node& n, Config& c, const std::string& where) {
    const auto s = scalar<std::string>(n, where, "a path");
    c.*field = s.empty() ? std::nullopt : std::optional<std::filesystem::path>(s);
  };
}

Setter string_list(std::vector<std::string> Config::*field) {
  return [field](const YAML::Node& n, Config& c, const std::string& where) {
    if (!n.IsSequence()) throw ConfigError(where + ": must be a list");
    std::vector<std::string> out;
    for (const auto& item : n) out.push_back(scalar<std::string>(item, where, "a string"));
    c.*field = std::move(out);
  };
}

Setter text(std::string Config::*field, const char* what, bool may_be_empty) {
  return [field, what, may_be_empty](const YAML::Node& n, Config& c, const std::string& where) {
    const auto v = scalar<std::string>(n, where, what);
    if (v.empty() && !may_be_empty) throw ConfigError(where + ": must not be empty");
    c.*field = v;
  };
}

template <typename Get>
Setter number_list_at(Get get, double min, double max, bool may_be_empty) {
  return [get, min, max, may_be_empty](const YAML::Node& n, Config& c, const std::string& where) {
    if (!n.IsSequence()) throw ConfigError(where + ": must be a list of numbers");
    std::vector<double> out;
    for (const auto& item : n) {
      const auto v = scalar<double>(item, where, "a number");
      if (!(v >= min && v <= max)) {
        throw ConfigError(where + ": " + std::to_string(v) + " is outside " + std::to_string(min) +
                          ".." + std::to_string(max));
      }
      out.push_back(v);
    }
    if (out.empty() && !may_be_empty) throw ConfigError(where + ": must not be empty");
    get(c, std::move(out));
  };
}

using ms = std::chrono::milliseconds;
constexpr long long kMaxMs = 24LL * 3600 * 1000;
constexpr long long kMaxBytes = 1LL << 30;

const std::map<std::string, Setter>& setters() {
  static const std::map<std::string, Setter> table = {
      {"listen",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         try {
           parse_listen(scalar<std::string>(n, where, "HOST:PORT"), c);
         } catch (const ConfigError& e) {
           throw ConfigError(where + ": " + e.what());
         }
       }},
      {"state_dir", path(&Config::state_dir)},
      {"database.file",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         c.database_file = scalar<std::string>(n, where, "a file name");
       }},
      {"database.readers", integer(&Config::database_readers, 1, 64)},
      {"database.busy_timeout_ms", integer(&Config::database_busy_timeout_ms, 0, 600'000)},
      {"database.retention_days",
       number_at([](Config& c, double v) { c.retention.max_age_days = v; }, 0, 36'500)},
      {"database.max_bytes",
       integer_at([](Config& c, long long v) { c.retention.max_bytes = v; }, 0, 1LL << 60)},
      {"database.min_free_bytes",
       integer_at([](Config& c, long long v) { c.retention.min_free_bytes = v; }, 0, 1LL << 60)},
      {"hardware.mode",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<std::string>(n, where, "sim or devices");
         if (v != "sim" && v != "devices") throw ConfigError(where + ": must be sim or devices");
         c.hardware_mode = v;
       }},
      {"hardware.sim.scene", path(&Config::sim_scene)},
      {"hardware.sim.variant",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         c.sim_variant = scalar<std::string>(n, where, "a variant name");
         if (c.sim_variant.empty()) throw ConfigError(where + ": must not be empty");
       }},
      {"hardware.sim.seed",
       integer_at([](Config& c, long long v) { c.sim_seed = static_cast<std::uint64_t>(v); }, 0,
                  (1LL << 62))},
      {"hardware.acquisition.sweep_pans_deg",
       number_list_at([](Config& c, std::vector<double> v) { c.acquisition.sweep_pans_deg = v; },
                      -180, 180, false)},
      {"hardware.acquisition.tilt_from_deg",
       number_at([](Config& c, double v) { c.acquisition.tilt_from_deg = v; }, -90, 90)},
      {"hardware.acquisition.tilt_to_deg",
       number_at([](Config& c, double v) { c.acquisition.tilt_to_deg = v; }, -90, 90)},
      {"hardware.acquisition.sweep_tilt_speed_deg_s",
       number_at([](Config& c, double v) { c.acquisition.sweep_tilt_speed_deg_s = v; }, 0.1,
                 200)},
      {"hardware.acquisition.image_pans_deg",
       number_list_at([](Config& c, std::vector<double> v) { c.acquisition.image_pans_deg = v; },
                      -180, 180, true)},
      {"hardware.acquisition.image_tilt_deg",
       number_at([](Config& c, double v) { c.acquisition.image_tilt_deg = v; }, -90, 90)},
      {"hardware.laser.device", text(&Config::laser_device, "a device path", false)},
      {"hardware.laser.baud",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<unsigned>(n, where, "9600, 19200, 38400 or 500000");
         if (v != 9600 && v != 19200 && v != 38400 && v != 500000) {
           throw ConfigError(where + ": " + std::to_string(v) +
                             " is not an LMS 200 rate (9600, 19200, 38400, 500000)");
         }
         c.laser_baud = v;
       }},
      {"hardware.laser.fov_deg",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<int>(n, where, "100 or 180");
         if (v != 100 && v != 180) throw ConfigError(where + ": must be 100 or 180");
         c.laser_fov_deg = v;
       }},
      {"hardware.laser.resolution_deg",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<double>(n, where, "0.25, 0.5 or 1");
         if (v != 0.25 && v != 0.5 && v != 1.0) {
           throw ConfigError(where + ": must be 0.25, 0.5 or 1");
         }
         c.laser_resolution_deg = v;
       }},
      {"hardware.pantilt.driver",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<std::string>(n, where, "ptu or powercube");
         if (v != "ptu" && v != "powercube") {
           throw ConfigError(where + ": '" + v + "' is not ptu or powercube");
         }
         c.pantilt_driver = v;
       }},
      {"hardware.pantilt.device", text(&Config::pantilt_device, "a device path", false)},
      {"hardware.pantilt.baud",
       integer_at([](Config& c, long long v) { c.pantilt_baud = static_cast<unsigned>(v); }, 300,
                  115200)},
      {"hardware.camera.source", text(&Config::camera_source, "a camera source", true)},
      {"hardware.camera.settle_frames", integer(&Config::camera_settle_frames, 0, 100)},
      {"hardware.calibration", optional_path(&Config::calibration_file)},
      {"hardware.poll_ms",
       integer_at([](Config& c, long long v) { c.hardware_poll = ms(v); }, 10, 600'000)},
      {"api.io_threads", integer(&Config::io_threads, 1, 64)},
      {"api.allow_anonymous_loopback", boolean(&Config::allow_anonymous_loopback)},
      {"api.web_root", optional_path(&Config::web_root)},
      {"api.tls.certificate", optional_path(&Config::tls_certificate)},
      {"api.tls.key", optional_path(&Config::tls_key)},
      {"api.max_body_bytes",
       integer_at([](Config& c, long long v) { c.limits.max_body_bytes = static_cast<std::size_t>(v); },
                  1024, kMaxBytes)},
      {"api.max_header_bytes",
       integer_at(
           [](Config& c, long long v) { c.limits.max_header_bytes = static_cast<std::size_t>(v); },
           1024, 1 << 20)},
      {"api.read_timeout_ms",
       integer_at([](Config& c, long long v) { c.limits.read_timeout = ms(v); }, 100, kMaxMs)},
      {"api.idle_timeout_ms",
       integer_at([](Config& c, long long v) { c.limits.idle_timeout = ms(v); }, 100, kMaxMs)},
      {"api.websocket.max_message_bytes",
       integer_at([](Config& c,
                     long long v) { c.limits.max_websocket_message_bytes = static_cast<std::size_t>(v); },
                  128, kMaxBytes)},
      {"api.websocket.idle_timeout_ms",
       integer_at([](Config& c, long long v) { c.limits.websocket_idle_timeout = ms(v); }, 100,
                  kMaxMs)},
      {"api.websocket.send_queue",
       integer_at(
           [](Config& c, long long v) { c.limits.websocket_send_queue = static_cast<std::size_t>(v); },
           1, 100'000)},
      {"api.websocket.write_timeout_ms",
       integer_at([](Config& c, long long v) { c.limits.websocket_write_timeout = ms(v); }, 10,
                  kMaxMs)},
      {"api.websocket.max_clients",
       integer_at(
           [](Config& c, long long v) { c.limits.max_websocket_clients = static_cast<std::size_t>(v); },
           1, 100'000)},
      {"api.max_json_depth",
       integer_at([](Config& c, long long v) { c.limits.max_json_depth = static_cast<int>(v); }, 2,
                  1000)},
      {"api.default_page_size",
       integer_at([](Config& c, long long v) { c.limits.default_page_size = static_cast<int>(v); },
                  1, 10'000)},
      {"api.max_page_size",
       integer_at([](Config& c, long long v) { c.limits.max_page_size = static_cast<int>(v); }, 1,
                  10'000)},
      {"api.ticket_ttl_s",
       integer_at([](Config& c, long long v) { c.limits.ticket_ttl = std::chrono::seconds(v); }, 1,
                  3600)},
      {"jobs.workers", integer(&Config::job_workers, 1, 64)},
      {"jobs.queue", integer(&Config::job_queue, 1, 100'000)},
      {"jobs.retry_after_s", integer(&Config::job_retry_after_s, 1, 3600)},
      {"jobs.shutdown_grace_ms",
       integer_at([](Config& c, long long v) { c.shutdown_grace = ms(v); }, 0, kMaxMs)},
      {"webhooks.allowed_hosts", string_list(&Config::webhook_allowed_hosts)},
      {"webhooks.allowed_networks", string_list(&Config::webhook_allowed_networks)},
      {"webhooks.allow_loopback", boolean(&Config::webhook_allow_loopback)},
      {"webhooks.timeout_ms",
       integer_at([](Config& c, long long v) { c.dispatcher.timeout = ms(v); }, 100, 600'000)},
      {"webhooks.batch",
       integer_at([](Config& c, long long v) { c.dispatcher.batch = static_cast<int>(v); }, 1, 1000)},
      {"webhooks.poll_ms",
       integer_at([](Config& c, long long v) { c.dispatcher.idle_poll = ms(v); }, 10, kMaxMs)},
      {"webhooks.backoff_initial_s",
       number_at([](Config& c, double v) { c.dispatcher.backoff_initial_s = v; }, 0.01, 86'400)},
      {"webhooks.backoff_factor",
       number_at([](Config& c, double v) { c.dispatcher.backoff_factor = v; }, 1.0, 100)},
      {"webhooks.backoff_max_s",
       number_at([](Config& c, double v) { c.dispatcher.backoff_max_s = v; }, 0.01, 7 * 86'400)},
      {"logging.level",
       [](const YAML::Node& n, Config& c, const std::string& where) {
         const auto v = scalar<std::string>(n, where, "a log level");
         for (const char* level : {"trace", "debug", "info", "warn", "error", "critical", "off"}) {
           if (v == level) {
             c.log_level = v;
             return;
           }
         }
         throw ConfigError(where + ": '" + v +
                           "' is not trace, debug, info, warn, error, critical or off");
       }},
  };
  return table;
}

void apply(const YAML::Node& node, const std::string& prefix, Config& config,
           const std::string& origin) {
  for (const auto& item : node) {
    const std::string name = item.first.as<std::string>();
    const std::string key = prefix.empty() ? name : std::string(prefix).append(".").append(name);
    const auto& table = setters();
    const auto it = table.find(key);
    if (it != table.end()) {
      it->second(item.second, config, where_of(origin, item.second, key));
      continue;
    }
    if (item.second.IsMap()) {
      const bool is_section = std::any_of(table.begin(), table.end(), [&](const auto& entry) {
        return entry.first.starts_with(key + ".");
      });
      if (is_section) {
        apply(item.second, key, config, origin);
        continue;
      }
    }
    throw ConfigError(where_of(origin, item.first, key) +
                      ": unknown key (docs/configuration.md lists the keys)");
  }
}

}  // namespace

std::optional<std::filesystem::path> default_web_root() {
  for (const char* dir : {PATROL_INSTALLED_WEB_ROOT, PATROL_BUILD_WEB_ROOT}) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(std::filesystem::path(dir) / "index.html", ec)) {
      return std::filesystem::path(dir);
    }
  }
  return std::nullopt;
}

std::filesystem::path default_sim_scene() {
  const std::filesystem::path installed = PATROL_INSTALLED_SCENE;
  std::error_code ec;
  return std::filesystem::is_regular_file(installed, ec)
             ? installed
             : std::filesystem::path(PATROL_SOURCE_SCENE);
}

std::filesystem::path Config::database_path() const {
  const std::filesystem::path file(database_file);
  return file.is_absolute() ? file : state_dir / file;
}

bool Config::listen_is_loopback() const {
  boost::system::error_code ec;
  const auto address = boost::asio::ip::make_address(listen_host, ec);
  return !ec && address.is_loopback();
}

void parse_listen(const std::string& text, Config& config) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos) throw ConfigError("'" + text + "' is not HOST:PORT");
  std::string host = text.substr(0, colon);
  const std::string port = text.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  if (host.empty()) host = "127.0.0.1";
  unsigned value = 0;
  const auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
  if (ec != std::errc() || ptr != port.data() + port.size() || value > 65535) {
    throw ConfigError("'" + text + "': '" + port + "' is not a port (0..65535)");
  }
  boost::system::error_code bad;
  boost::asio::ip::make_address(host, bad);
  if (bad) throw ConfigError("'" + text + "': '" + host + "' is not an IP address");
  config.listen_host = host;
  config.listen_port = static_cast<std::uint16_t>(value);
}

Config parse_config(const std::string& yaml, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": not valid YAML: " + e.what());
  }
  Config config;
  if (root.IsNull()) return config;
  if (!root.IsMap()) throw ConfigError(origin + ": the top level must be a mapping of keys");
  apply(root, "", config, origin);
  if (config.tls_certificate.has_value() != config.tls_key.has_value()) {
    throw ConfigError(origin + ": api.tls.certificate and api.tls.key go together");
  }
  if (config.laser_fov_deg == 180 && config.laser_resolution_deg == 0.25) {
    throw ConfigError(origin +
                      ": hardware.laser: the LMS 200 has no 180 deg variant at 0.25 deg "
                      "(use fov_deg 100, or resolution_deg 0.5 or 1)");
  }
  if (config.limits.default_page_size > config.limits.max_page_size) {
    throw ConfigError(origin + ": api.default_page_size is larger than api.max_page_size");
  }
  return config;
}

Config load_config(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file.string() + ": cannot read the configuration file");
  std::stringstream text;
  text << in.rdbuf();
  return parse_config(text.str(), file.string());
}

std::vector<std::string> config_keys() {
  std::vector<std::string> keys;
  for (const auto& [key, setter] : setters()) keys.push_back(key);
  return keys;
}

}  // namespace patrol::daemon
