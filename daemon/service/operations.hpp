#pragma once

#include <boost/asio/io_context.hpp>
#include <chrono>
#include <filesystem>
#include <functional>

#include "api/pipeline_service.hpp"
#include "api/services.hpp"
#include "daemon/service/config.hpp"
#include "daemon/service/job_pool.hpp"
#include "daemon/webhooks/destination_policy.hpp"
#include "daemon/webhooks/dispatcher.hpp"
#include "storage/database.hpp"

namespace patrol::daemon {

/// The daemon's side of the API's DaemonService: status, the webhook destination
/// policy and the operations that run on the job pool.
class Operations : public api::DaemonService {
 public:
  Operations(const Config& config, storage::Database& db, JobPool& jobs,
             webhooks::Dispatcher& dispatcher, boost::asio::io_context& dispatcher_io,
             webhooks::DestinationPolicy policy, std::function<double()> now);

  nlohmann::json status() override;
  void check_webhook_destination(const std::string& url) override;
  std::string webhook_secret(const std::optional<std::string>& given) override;
  std::int64_t test_webhook(const storage::Webhook& hook, const api::Principal& by) override;
  std::int64_t backup(const api::Principal& by) override;

  /// What /status says about the daemon's own state ("starting", "ready", "stopping").
  void set_state(std::string state) { state_ = std::move(state); }
  /// The pipeline whose hardware and patrol /status reports (may stay null).
  void set_pipeline(api::PipelineService* pipeline) { pipeline_ = pipeline; }

 private:
  const Config& config_;
  storage::Database& db_;
  JobPool& jobs_;
  webhooks::Dispatcher& dispatcher_;
  boost::asio::io_context& dispatcher_io_;
  webhooks::DestinationPolicy policy_;
  std::function<double()> now_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::string state_ = "starting";
  api::PipelineService* pipeline_ = nullptr;
};

/// The destination policy of the webhook configuration keys; ConfigError for a bad network.
webhooks::DestinationPolicy destination_policy(const Config& config);

}  // namespace patrol::daemon
