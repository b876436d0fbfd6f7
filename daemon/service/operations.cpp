#include "daemon/service/operations.hpp"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/use_future.hpp>
#include <ctime>

#include "api/problem.hpp"
#include "daemon/webhooks/signature.hpp"
#include "storage/audit_log.hpp"
#include "storage/counts.hpp"

namespace patrol::daemon {
namespace asio = boost::asio;

webhooks::DestinationPolicy destination_policy(const Config& config) {
  webhooks::DestinationPolicy policy;
  policy.allowed_hosts = config.webhook_allowed_hosts;
  policy.allow_loopback = config.webhook_allow_loopback;
  for (const auto& n : config.webhook_allowed_networks) {
    try {
      policy.allowed_networks.push_back(webhooks::parse_network(n));
    } catch (const std::invalid_argument& e) {
      throw ConfigError("webhooks.allowed_networks: " + std::string(e.what()));
    }
  }
  return policy;
}

Operations::Operations(const Config& config, storage::Database& db, JobPool& jobs,
                       webhooks::Dispatcher& dispatcher, asio::io_context& dispatcher_io,
                       webhooks::DestinationPolicy policy, std::function<double()> now)
    : config_(config),
      db_(db),
      jobs_(jobs),
      dispatcher_(dispatcher),
      dispatcher_io_(dispatcher_io),
      policy_(std::move(policy)),
      now_(std::move(now)) {}

nlohmann::json Operations::status() {
  const storage::Counts counts = storage::read_counts(db_);
  const JobPool::Stats jobs = jobs_.stats();
  std::error_code ec;
  nlohmann::json pipeline = pipeline_ != nullptr ? pipeline_->status() : nlohmann::json::object();
  nlohmann::json hardware = {
      {"mode", config_.hardware_mode},
      {"scene", config_.hardware_mode == "sim" ? nlohmann::json(config_.sim_scene.string())
                                               : nlohmann::json(nullptr)},
      {"acquisition", "none"},
      {"devices", nlohmann::json::array()}};
  if (pipeline.contains("hardware")) hardware.update(pipeline["hardware"]);
  return {
      {"version", PATROL_VERSION},
      {"state", state_},
      {"uptime_s",
       std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count()},
      {"hardware", hardware},
      {"jobs",
       {{"workers", jobs.workers},
        {"queue_capacity", jobs.capacity},
        {"queued", jobs.queued},
        {"running", jobs.running}}},
      {"patrol", pipeline.value("patrol", nlohmann::json(nullptr))},
      {"alarms",
       {{"open", counts.alarms_open},
        {"acknowledged", counts.alarms_acknowledged},
        {"resolved", counts.alarms_resolved}}},
      {"events", {{"last_seq", counts.last_event_seq}}},
      {"webhooks",
       {{"pending_deliveries", counts.deliveries_pending},
        {"failing_deliveries", counts.deliveries_failing}}},
      {"database",
       {{"path", db_.path().string()}, {"bytes", std::filesystem::file_size(db_.path(), ec)}}},
  };
}

void Operations::check_webhook_destination(const std::string& url_text) {
  try {
    const webhooks::Url url = webhooks::parse_url(url_text);
    boost::system::error_code ec;
    const auto literal = asio::ip::make_address(url.host, ec);
    std::vector<asio::ip::address> resolved;
    if (!ec) {
      resolved.push_back(literal);
    } else {
      // A name: resolve it now (the dispatcher resolves again at each delivery and
      // checks those addresses too, so a DNS answer that changes later is caught then).
      asio::ip::tcp::resolver resolver(dispatcher_io_);
      const auto results = resolver.resolve(url.host, std::to_string(url.port), ec);
      if (ec) {
        throw webhooks::DestinationRefused("webhook host '" + url.host +
                                           "' does not resolve: " + ec.message());
      }
      for (const auto& r : results) resolved.push_back(r.endpoint().address());
    }
    policy_.permitted(url, resolved);
  } catch (const webhooks::DestinationRefused& e) {
    throw api::invalid_field("url", e.what());
  }
}

std::string Operations::webhook_secret(const std::optional<std::string>& given) {
  if (!given) return webhooks::generate_secret();
  try {
    webhooks::Signer check(*given);
  } catch (const std::invalid_argument& e) {
    throw api::invalid_field(
        "secret", std::string("not a Standard Webhooks secret (whsec_<base64>): ") + e.what());
  }
  return *given;
}

std::int64_t Operations::test_webhook(const storage::Webhook& hook, const api::Principal& by) {
  return jobs_.submit(
      "webhook.test", {{"webhook_id", hook.id}, {"requested_by", by.name}},
      [this, hook, by](JobContext&) {
        storage::Delivery d;
        d.webhook_id = hook.id;
        d.url = hook.url;
        d.secret = hook.secret;
        d.event = {0,
                   "webhook.test",
                   {{"webhook_id", hook.id},
                    {"message", "test delivery from patrold"},
                    {"requested_by", by.name}},
                   now_()};
        const auto started = std::chrono::steady_clock::now();
        auto future = asio::co_spawn(dispatcher_io_, dispatcher_.send(d), asio::use_future);
        const webhooks::Dispatcher::Outcome out = future.get();
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started)
                .count();
        return nlohmann::json{{"delivered", out.delivered},
                              {"status", out.status ? nlohmann::json(*out.status) : nullptr},
                              {"error", out.error.empty() ? nullptr : nlohmann::json(out.error)},
                              {"duration_ms", ms}};
      });
}

std::int64_t Operations::backup(const api::Principal& by) {
  const std::filesystem::path dir = config_.state_dir / "backups";
  return jobs_.submit("db.backup", {{"requested_by", by.name}}, [this, dir, by](JobContext& ctx) {
    std::filesystem::create_directories(dir);
    const auto t = static_cast<std::time_t>(now_());
    std::tm tm{};
    gmtime_r(&t, &tm);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &tm);
    const std::filesystem::path out =
        dir / ("patrol-" + std::string(stamp) + "-job" + std::to_string(ctx.id()) + ".db");
    ctx.progress(0.0, "copying");
    db_.backup_to(out);
    storage::AuditLog(db_).append(
        {0, now_(), by.name, "db.backup", "db", {{"file", out.string()}}});
    return nlohmann::json{{"file", out.string()}, {"bytes", std::filesystem::file_size(out)}};
  });
}

}  // namespace patrol::daemon
