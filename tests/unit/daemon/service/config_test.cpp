#include "daemon/service/config.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace patrol::daemon {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Config, DefaultsAreTheSimulatedLoopbackDaemon) {
  const Config c = parse_config("", "empty");
  EXPECT_EQ(c.listen_host, "127.0.0.1");
  EXPECT_EQ(c.listen_port, 8080);
  EXPECT_EQ(c.state_dir, "var");
  EXPECT_EQ(c.hardware_mode, "sim");
  // Found whatever the working folder: an absolute path to a scene that exists.
  EXPECT_TRUE(c.sim_scene.is_absolute()) << c.sim_scene;
  EXPECT_EQ(c.sim_scene.filename(), "paper_lab.json");
  EXPECT_TRUE(std::filesystem::is_regular_file(c.sim_scene)) << c.sim_scene;
  EXPECT_TRUE(c.listen_is_loopback());
  EXPECT_EQ(c.database_path(), std::filesystem::path("var") / "patrol.db");
}

TEST(Config, ReadsNestedKeys) {
  const Config c = parse_config(R"(
listen: "[::1]:9000"
jobs: {workers: 3, queue: 20}
api:
  max_body_bytes: 4096
  websocket: {send_queue: 10}
webhooks:
  allowed_networks: [10.0.0.0/8]
  allow_loopback: true
logging: {level: debug}
)",
                                "t.yaml");
  EXPECT_EQ(c.listen_host, "::1");
  EXPECT_EQ(c.listen_port, 9000);
  EXPECT_EQ(c.job_workers, 3);
  EXPECT_EQ(c.job_queue, 20U);
  EXPECT_EQ(c.limits.max_body_bytes, 4096U);
  EXPECT_EQ(c.limits.websocket_send_queue, 10U);
  EXPECT_EQ(c.webhook_allowed_networks, std::vector<std::string>{"10.0.0.0/8"});
  EXPECT_TRUE(c.webhook_allow_loopback);
  EXPECT_EQ(c.log_level, "debug");
}

TEST(Config, ErrorsNameFileLineAndKey) {
  auto message = [](const std::string& yaml) {
    try {
      parse_config(yaml, "bad.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("jobs:\n  wokers: 2\n").find("bad.yaml:2: jobs.wokers: unknown key"), 0U)
      << message("jobs:\n  wokers: 2\n");
  EXPECT_NE(message("jobs: {workers: many}").find("jobs.workers: 'many' is not a whole number"),
            std::string::npos);
  EXPECT_NE(message("jobs: {workers: 0}").find("outside 1..64"), std::string::npos);
  EXPECT_NE(message("listen: localhost:80").find("is not an IP address"), std::string::npos);
  EXPECT_NE(message("listen: 1.2.3.4:99999").find("is not a port"), std::string::npos);
  EXPECT_NE(message("hardware: {mode: real}").find("must be sim or devices"), std::string::npos);
  EXPECT_NE(message("api: {tls: {certificate: a.pem}}").find("go together"), std::string::npos);
  EXPECT_NE(message("[1, 2]").find("top level"), std::string::npos);
  EXPECT_NE(message("a: [").find("not valid YAML"), std::string::npos);
}

TEST(Config, EveryKeyIsDocumentedAndInTheExample) {
  const std::string doc = read_file(PATROL_SOURCE_DIR "/docs/configuration.md");
  const Config example = load_config(PATROL_SOURCE_DIR "/config/patrold.example.yaml");
  for (const auto& key : config_keys()) {
    EXPECT_NE(doc.find("| `" + key + "` |"), std::string::npos) << key << " is not documented";
  }
  // The example holds the defaults, so it documents them too.
  const Config defaults;
  EXPECT_EQ(example.listen_port, defaults.listen_port);
  EXPECT_EQ(example.limits.max_body_bytes, defaults.limits.max_body_bytes);
  EXPECT_EQ(example.limits.websocket_write_timeout, defaults.limits.websocket_write_timeout);
  EXPECT_EQ(example.job_queue, defaults.job_queue);
  EXPECT_EQ(example.dispatcher.timeout, defaults.dispatcher.timeout);
  EXPECT_EQ(example.dispatcher.backoff_max_s, defaults.dispatcher.backoff_max_s);
  EXPECT_EQ(example.web_root, defaults.web_root);
  EXPECT_EQ(example.laser_device, defaults.laser_device);
  EXPECT_EQ(example.retention.max_age_days, defaults.retention.max_age_days);
  EXPECT_EQ(example.retention.max_bytes, defaults.retention.max_bytes);
  EXPECT_EQ(example.retention.min_free_bytes, defaults.retention.min_free_bytes);
  EXPECT_EQ(example.laser_baud, defaults.laser_baud);
  EXPECT_EQ(example.pantilt_driver, defaults.pantilt_driver);
  EXPECT_EQ(example.camera_source, defaults.camera_source);
  EXPECT_EQ(example.hardware_poll, defaults.hardware_poll);
  EXPECT_EQ(example.acquisition.sweep_pans_deg, defaults.acquisition.sweep_pans_deg);
  EXPECT_EQ(example.acquisition.image_pans_deg, defaults.acquisition.image_pans_deg);
  EXPECT_EQ(example.calibration_file, defaults.calibration_file);
}

TEST(Config, RealDevicesAreConfiguredAndCheckedKeyByKey) {
  const Config c = parse_config(
      "hardware:\n"
      "  mode: devices\n"
      "  laser: {device: /dev/serial/by-id/lms, baud: 38400, fov_deg: 180, resolution_deg: 0.5}\n"
      "  pantilt: {driver: powercube, device: /dev/ttyS1, baud: 19200}\n"
      "  camera: {source: 'images:/data/img_%04d.png', settle_frames: 0}\n"
      "  calibration: /etc/patrold/calibration.json\n"
      "  poll_ms: 250\n"
      "  acquisition: {sweep_pans_deg: [0], image_pans_deg: [], tilt_to_deg: 20}\n",
      "dev.yaml");
  EXPECT_EQ(c.hardware_mode, "devices");
  EXPECT_EQ(c.laser_device, "/dev/serial/by-id/lms");
  EXPECT_EQ(c.laser_baud, 38400U);
  EXPECT_EQ(c.laser_fov_deg, 180);
  EXPECT_DOUBLE_EQ(c.laser_resolution_deg, 0.5);
  EXPECT_EQ(c.pantilt_driver, "powercube");
  EXPECT_EQ(c.pantilt_device, "/dev/ttyS1");
  EXPECT_EQ(c.pantilt_baud, 19200U);
  EXPECT_EQ(c.camera_source, "images:/data/img_%04d.png");
  EXPECT_EQ(c.camera_settle_frames, 0);
  EXPECT_EQ(c.calibration_file, std::filesystem::path("/etc/patrold/calibration.json"));
  EXPECT_EQ(c.hardware_poll, std::chrono::milliseconds(250));
  EXPECT_EQ(c.acquisition.sweep_pans_deg, std::vector<double>{0.0});
  EXPECT_TRUE(c.acquisition.image_pans_deg.empty());
  EXPECT_DOUBLE_EQ(c.acquisition.tilt_to_deg, 20.0);
  EXPECT_DOUBLE_EQ(c.acquisition.tilt_from_deg, -40.0);  // untouched: the paper's

  const auto message = [](const std::string& yaml) {
    try {
      parse_config(yaml, "bad.yaml");
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("hardware: {laser: {baud: 115200}}").find("not an LMS 200 rate"),
            std::string::npos);
  EXPECT_NE(message("hardware: {laser: {fov_deg: 180}}").find("no 180 deg variant at 0.25"),
            std::string::npos);
  EXPECT_NE(message("hardware: {laser: {resolution_deg: 0.3}}").find("0.25, 0.5 or 1"),
            std::string::npos);
  EXPECT_NE(message("hardware: {pantilt: {driver: evi}}").find("'evi' is not ptu or powercube"),
            std::string::npos);
  EXPECT_NE(message("hardware: {laser: {device: ''}}").find("must not be empty"),
            std::string::npos);
  EXPECT_NE(message("hardware: {acquisition: {sweep_pans_deg: []}}").find("must not be empty"),
            std::string::npos);
  EXPECT_NE(message("hardware: {acquisition: {sweep_pans_deg: [0, 400]}}").find("outside"),
            std::string::npos);
  EXPECT_NE(message("hardware: {camera: {sourc: x}}").find("hardware.camera.sourc: unknown key"),
            std::string::npos);
}

}  // namespace
}  // namespace patrol::daemon
