#include "daemon/service/app.hpp"

#include <unistd.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/steady_timer.hpp>
#include <cmath>
#include <cstdlib>
#include <future>
#include <thread>

#include "api/event_hub.hpp"
#include "api/log.hpp"
#include "api/metrics.hpp"
#include "api/router.hpp"
#include "api/routes/routes.hpp"
#include "api/server.hpp"
#include "daemon/service/device_hardware.hpp"
#include "daemon/service/job_pool.hpp"
#include "daemon/service/logging.hpp"
#include "daemon/service/operations.hpp"
#include "daemon/service/pipeline.hpp"
#include "daemon/service/sim_hardware.hpp"
#include "daemon/service/systemd_notify.hpp"
#include "daemon/webhooks/dispatcher.hpp"
#include "hardware/dataset/dataset.hpp"
#include "storage/counts.hpp"
#include "storage/database.hpp"
#include "storage/event_log.hpp"
#include "storage/job_repository.hpp"
#include "storage/token_repository.hpp"
#include "storage/webhook_repository.hpp"

namespace patrol::daemon {
namespace asio = boost::asio;

namespace {

/// How often STATUS= is refreshed and the loops' progress checked (the watchdog ping
/// interval is half of WatchdogSec when that is shorter).
constexpr std::chrono::seconds kHousekeeping{10};
/// After the last request was answered on shutdown, time given to websocket close
/// frames and answers in flight before the I/O threads stop.
constexpr std::chrono::milliseconds kDrain{300};
/// How often the event log is checked for events another process committed (patrolctl,
/// a second writer), so websocket clients see those too, not only the daemon's own.
constexpr std::chrono::milliseconds kEventPoll{250};

double unix_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::shared_ptr<spdlog::logger> log() { return api::component_logger("daemon"); }

/// Progress of every loop the watchdog vouches for: a loop passes when the marker it
/// was sent at the previous check has come back.
class LoopProgress {
 public:
  /// Sends a marker into `io`; `check` afterwards says whether the previous one ran.
  void send(asio::io_context& io) {
    asio::post(io, [this, n = sent_.load()] { seen_.store(n); });
    ++sent_;
  }
  bool previous_ran() const { return seen_.load() + 1 >= sent_.load(); }

 private:
  std::atomic<std::uint64_t> sent_{0};
  std::atomic<std::uint64_t> seen_{0};
};

void describe_metrics(api::Metrics& metrics) {
  using T = api::Metrics::Type;
  metrics.describe("patrol_build_info", T::kGauge, "Always 1; the version is a label");
  metrics.set("patrol_build_info", {{"version", PATROL_VERSION}}, 1);
  metrics.describe("patrol_alarms", T::kGauge, "Alarms in storage, by state");
  metrics.describe("patrol_webhook_deliveries_total", T::kCounter,
                   "Webhook delivery attempts, by outcome (delivered, failed)");
  metrics.describe("patrol_webhook_outbox_pending", T::kGauge,
                   "Webhook deliveries owed (not yet delivered)");
  metrics.describe("patrol_events_last_seq", T::kGauge, "Sequence number of the newest event");
  metrics.describe("patrol_websocket_clients", T::kGauge, "Websocket clients connected");
  metrics.describe("patrol_websocket_dropped_total", T::kCounter,
                   "Websocket clients dropped because they stopped reading");
  metrics.describe("patrol_hardware_up", T::kGauge,
                   "1 when the hardware of the configured mode is available");
}

DeviceHardwareParams device_params(const Config& config, const AcquisitionParams& acquisition) {
  DeviceHardwareParams p;
  p.laser.device = config.laser_device;
  switch (config.laser_baud) {
    case 9600:
      p.laser.baud = sick::BaudRate::k9600;
      break;
    case 19200:
      p.laser.baud = sick::BaudRate::k19200;
      break;
    case 38400:
      p.laser.baud = sick::BaudRate::k38400;
      break;
    default:
      p.laser.baud = sick::BaudRate::k500000;
      break;
  }
  p.laser.variant = {static_cast<std::uint16_t>(config.laser_fov_deg),
                     static_cast<std::uint16_t>(std::lround(config.laser_resolution_deg * 100))};
  p.pantilt_driver = config.pantilt_driver;
  p.ptu.device = config.pantilt_device;
  p.ptu.baud = config.pantilt_baud;
  p.powercube.device = config.pantilt_device;
  p.powercube.baud = config.pantilt_baud;
  if (config.calibration_file) {
    try {
      p.calibration = read_calibration_file(*config.calibration_file);
    } catch (const DatasetError& e) {
      throw ConfigError(std::string("hardware.calibration: ") + e.what());
    }
  }
  if (!config.camera_source.empty()) {
    try {
      p.camera = drivers::parse_camera_source(config.camera_source);
    } catch (const std::invalid_argument& e) {
      throw ConfigError(std::string("hardware.camera.source: ") + e.what());
    }
    p.camera->settle_frames = config.camera_settle_frames;
  }
  p.acquisition = acquisition;
  p.poll = config.hardware_poll;
  return p;
}

}  // namespace

Config resolve_config(CommandLine& cl) {
  Config config;
  if (const char* state = std::getenv("STATE_DIRECTORY"); state != nullptr && *state != '\0') {
    // systemd passes one path per StateDirectory= entry, separated by ':'.
    const std::string dirs(state);
    config.state_dir = dirs.substr(0, dirs.find(':'));
  }
  std::optional<std::filesystem::path> file = cl.config_file;
  if (!file) {
    // Under systemd: /etc/patrold/patrold.yaml (ConfigurationDirectory=) when it exists.
    if (const char* dir = std::getenv("CONFIGURATION_DIRECTORY"); dir != nullptr && *dir != '\0') {
      const std::string dirs(dir);
      const std::filesystem::path candidate =
          std::filesystem::path(dirs.substr(0, dirs.find(':'))) / "patrold.yaml";
      if (std::filesystem::exists(candidate)) file = candidate;
    }
  }
  if (file) {
    const std::filesystem::path keep_state = config.state_dir;
    config = load_config(*file);
    // A file that names no state_dir keeps systemd's.
    if (config.state_dir == Config{}.state_dir) config.state_dir = keep_state;
  }
  cl.config_file = file;  // SIGHUP re-reads the file that was used
  if (cl.listen) parse_listen(*cl.listen, config);
  if (cl.state_dir) config.state_dir = *cl.state_dir;
  return config;
}

int run_daemon(const Config& config, const std::optional<std::filesystem::path>& config_file) {
  setup_logging(config.log_level);
  SystemdNotifier notifier;
  log()->info("patrold {} starting (hardware: {}, state: {})", PATROL_VERSION, config.hardware_mode,
              config.state_dir.string());

  notifier.status("opening the database");
  std::filesystem::create_directories(config.state_dir);
  storage::DatabaseOptions db_options;
  db_options.readers = config.database_readers;
  db_options.busy_timeout_ms = config.database_busy_timeout_ms;
  storage::Database db(config.database_path(), db_options);
  if (const int n = storage::JobRepository(db).fail_unfinished(
          "interrupted: the daemon stopped while the job was queued or running", unix_now());
      n > 0) {
    log()->warn("{} job(s) left unfinished by the previous run are marked failed", n);
  }

  storage::TokenRepository tokens(db);
  storage::WebhookRepository webhook_repo(db);
  storage::EventLog events(db);
  const bool anonymous = config.allow_anonymous_loopback && config.hardware_mode == "sim" &&
                         config.listen_is_loopback();
  if (!tokens.any_active()) {
    if (anonymous) {
      log()->warn(
          "no API token exists: loopback clients act as admin without authentication "
          "(simulated default on {}); `patrolctl token create` ends this",
          config.listen_host);
    } else {
      log()->warn(
          "no API token exists: every API request is refused until `patrolctl token "
          "create --role admin --name NAME` makes one");
    }
  }

  api::Metrics metrics;
  describe_metrics(metrics);
  metrics.set("patrol_hardware_up", {{"mode", config.hardware_mode}}, 0);

  // The hub outlives the I/O context: websocket sessions still queued in it when it is
  // destroyed unregister from the hub (declared after it, the hub was freed first).
  api::EventHub hub;
  asio::io_context api_io(config.io_threads);
  asio::io_context dispatcher_io(1);
  auto dispatcher_work = asio::make_work_guard(dispatcher_io);

  webhooks::Dispatcher dispatcher(dispatcher_io, webhook_repo, destination_policy(config),
                                  config.dispatcher, unix_now);
  dispatcher.set_observer(
      [&metrics](const storage::Delivery& d, const webhooks::Dispatcher::Outcome& out) {
        metrics.increment("patrol_webhook_deliveries_total",
                          {{"outcome", out.delivered ? "delivered" : "failed"}});
        if (!out.delivered) {
          api::component_logger("webhooks")
              ->warn("delivery {} of event {} to webhook {} failed (attempt {}): {}", d.id,
                     d.event.seq, d.webhook_id, d.attempts + 1, out.error);
        }
      });

  auto events_committed = [&hub, &dispatcher] {
    hub.wake_all();
    dispatcher.wake();
  };

  JobPoolParams pool_params;
  pool_params.workers = config.job_workers;
  pool_params.queue = config.job_queue;
  pool_params.retry_after_s = config.job_retry_after_s;
  JobPool jobs(db, pool_params, unix_now, events_committed, metrics);
  Operations operations(config, db, jobs, dispatcher, dispatcher_io, destination_policy(config),
                        unix_now);

  // The hardware: in simulation the scene's world and the simulated rig, owned by one
  // thread. It is up (world built) before READY=1. On real devices the drivers are
  // opened once the pipeline listens to their health, so a device absent at start is a
  // hardware.fault like any other, and the daemon serves regardless.
  std::unique_ptr<Hardware> hardware;
  DeviceHardware* devices = nullptr;
  AcquisitionParams acquisition = config.acquisition;
  acquisition.images_optional = true;  // without the camera a stop is spatial only
  if (config.hardware_mode == "sim") {
    notifier.status("building the simulated world");
    const auto t0 = std::chrono::steady_clock::now();
    SimHardwareParams hp;
    hp.scene = config.sim_scene;
    hp.variant = config.sim_variant;
    hp.seed = config.sim_seed;
    hp.acquisition = acquisition;
    auto sim = std::make_unique<SimHardware>(hp);
    log()->info("simulated hardware up: scene '{}' ({}), variant '{}', built in {:.1f} s",
                sim->scene().name, config.sim_scene.string(), config.sim_variant,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    hardware = std::move(sim);
    metrics.set("patrol_hardware_up", {{"mode", config.hardware_mode}}, 1);
  } else {
    auto real = std::make_unique<DeviceHardware>(device_params(config, acquisition));
    devices = real.get();
    hardware = std::move(real);
  }
  PipelineParams pipeline_params;
  pipeline_params.retention = config.retention;
  Pipeline pipeline(db, jobs, hardware.get(), pipeline_params, unix_now, events_committed, metrics);
  if (devices != nullptr) {
    notifier.status("opening the devices");
    devices->start();
    const auto down = devices->unavailable();
    log()->info("devices: laser on {}, pan-tilt ({}) on {}, camera '{}'; {} unavailable",
                config.laser_device, config.pantilt_driver, config.pantilt_device,
                config.camera_source, down.size());
    metrics.set("patrol_hardware_up", {{"mode", config.hardware_mode}},
                down.count("laser") + down.count("pan-tilt") == 0 ? 1 : 0);
  }
  operations.set_pipeline(&pipeline);

  metrics.add_collector([&db, &hub](api::Metrics& m) {
    const storage::Counts c = storage::read_counts(db);
    m.set("patrol_alarms", {{"state", "open"}}, static_cast<double>(c.alarms_open));
    m.set("patrol_alarms", {{"state", "acknowledged"}}, static_cast<double>(c.alarms_acknowledged));
    m.set("patrol_alarms", {{"state", "resolved"}}, static_cast<double>(c.alarms_resolved));
    m.set("patrol_webhook_outbox_pending", {}, static_cast<double>(c.deliveries_pending));
    m.set("patrol_events_last_seq", {}, static_cast<double>(c.last_event_seq));
    m.set("patrol_websocket_clients", {}, static_cast<double>(hub.size()));
    m.set("patrol_websocket_dropped_total", {}, static_cast<double>(hub.dropped()));
  });

  api::Authenticator auth(tokens, anonymous);
  api::TicketStore tickets(config.limits.ticket_ttl, config.limits.max_tickets);
  api::Router router(auth, tickets, metrics, config.limits);
  api::RouteDeps deps{db,
                      jobs,
                      operations,
                      metrics,
                      tickets,
                      hub,
                      events_committed,
                      unix_now,
                      config.web_root,
                      &pipeline};
  api::add_all_routes(router, deps);

  std::optional<api::TlsFiles> tls;
  if (config.tls_certificate) tls = api::TlsFiles{*config.tls_certificate, *config.tls_key};
  api::Server server(api_io, router, hub, events, tls);
  const asio::ip::tcp::endpoint bound =
      server.listen({asio::ip::make_address(config.listen_host), config.listen_port});
  const std::string url = std::string(server.tls() ? "https" : "http") + "://" +
                          (bound.address().is_v6() ? "[" + bound.address().to_string() + "]"
                                                   : bound.address().to_string()) +
                          ":" + std::to_string(bound.port());
  server.start();
  dispatcher.start();

  // Stop and reload signals arrive on the I/O context; the shutdown itself runs on the
  // main thread, which does not serve requests, so it may block for the grace period.
  std::promise<int> stop_signal;
  asio::signal_set signals(api_io, SIGTERM, SIGINT, SIGHUP);
  std::function<void(const boost::system::error_code&, int)> on_signal =
      [&](const boost::system::error_code& ec, int signo) {
        if (ec) return;
        if (signo != SIGHUP) {
          stop_signal.set_value(signo);
          return;
        }
        notifier.reloading();
        if (config_file) {
          try {
            const Config fresh = load_config(*config_file);
            set_log_level(fresh.log_level);
            log()->info("SIGHUP: reloaded {}: log level {}; other changes need a restart",
                        config_file->string(), fresh.log_level);
          } catch (const std::exception& e) {
            log()->error("SIGHUP: keeping the running configuration: {}", e.what());
          }
        } else {
          log()->info("SIGHUP: no configuration file to reload");
        }
        notifier.ready("reloaded; serving " + url);
        signals.async_wait(on_signal);
      };
  signals.async_wait(on_signal);

  // Housekeeping: STATUS= and, when systemd asks for one, the watchdog ping, sent only
  // when the API's I/O threads (this timer runs on them), the webhook loop and the
  // database all answered since the previous check.
  const auto watchdog = SystemdNotifier::watchdog_interval();
  const auto period = watchdog ? std::min<std::chrono::microseconds>(*watchdog / 2, kHousekeeping)
                               : std::chrono::microseconds(kHousekeeping);
  LoopProgress dispatcher_progress;
  asio::steady_timer housekeeping(api_io);
  std::function<void(const boost::system::error_code&)> tick =
      [&](const boost::system::error_code& ec) {
        if (ec) return;
        bool healthy = dispatcher_progress.previous_ran();
        std::string status;
        try {
          const storage::Counts c = storage::read_counts(db);
          const auto s = jobs.stats();
          status = "serving " + url + "; " + std::to_string(c.alarms_open) + " open alarm(s), " +
                   std::to_string(s.running) + " job(s) running, " +
                   std::to_string(c.deliveries_pending) + " webhook deliveries owed";
        } catch (const std::exception& e) {
          healthy = false;
          status = std::string("database unavailable: ") + e.what();
        }
        notifier.status(status);
        if (watchdog) {
          if (healthy) {
            notifier.watchdog();
          } else {
            log()->warn("watchdog not pinged: {}",
                        dispatcher_progress.previous_ran() ? status : "the webhook loop is stuck");
          }
        }
        dispatcher_progress.send(dispatcher_io);
        housekeeping.expires_after(period);
        housekeeping.async_wait(tick);
      };
  housekeeping.expires_after(std::chrono::milliseconds(0));
  housekeeping.async_wait(tick);

  std::int64_t announced_seq = events.last_seq();
  asio::steady_timer event_poll(api_io);
  std::function<void(const boost::system::error_code&)> poll_events =
      [&](const boost::system::error_code& ec) {
        if (ec) return;
        try {
          const std::int64_t last = events.last_seq();
          if (last > announced_seq) {
            announced_seq = last;
            hub.wake_all();
          }
        } catch (const std::exception& e) {
          log()->warn("cannot read the event log: {}", e.what());
        }
        event_poll.expires_after(kEventPoll);
        event_poll.async_wait(poll_events);
      };
  event_poll.expires_after(kEventPoll);
  event_poll.async_wait(poll_events);

  std::vector<std::thread> threads;
  threads.emplace_back([&dispatcher_io] { dispatcher_io.run(); });
  for (int i = 0; i < config.io_threads; ++i) threads.emplace_back([&api_io] { api_io.run(); });

  operations.set_state("ready");
  log()->info("listening on {}", url);
  notifier.ready("serving " + url);

  const int signo = stop_signal.get_future().get();
  log()->info("{} received: shutting down (grace {} ms)", signo == SIGTERM ? "SIGTERM" : "SIGINT",
              config.shutdown_grace.count());
  notifier.stopping("shutting down");
  operations.set_state("stopping");
  server.stop();
  const bool jobs_stopped = jobs.shutdown(config.shutdown_grace);
  dispatcher.stop();
  asio::post(api_io, [&] {  // timers belong to the I/O threads; cancel them there
    housekeeping.cancel();
    event_poll.cancel();
    signals.cancel();
  });
  std::this_thread::sleep_for(kDrain);
  api_io.stop();
  dispatcher_work.reset();
  dispatcher_io.stop();
  for (auto& t : threads) t.join();
  try {
    db.checkpoint();
  } catch (const std::exception& e) {
    log()->warn("final checkpoint failed (the WAL keeps everything): {}", e.what());
  }
  if (!jobs_stopped) {
    // A job ignored its cancellation: it is recorded failed, and its thread ends with
    // the process. Everything committed is in the WAL, as after a crash.
    log()->warn("stopped with a job still running; it is recorded failed");
    spdlog::shutdown();
    std::_Exit(0);
  }
  log()->info("stopped");
  spdlog::shutdown();
  return 0;
}

}  // namespace patrol::daemon
