#pragma once

// Boost 1.74's awaitable.hpp uses std::exchange without including <utility>, so
// <utility> must come first (clang-format would sort it after the Boost headers).
// clang-format off
#include <utility>
// clang-format on
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ssl/context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <utility>

#include "daemon/webhooks/destination_policy.hpp"
#include "storage/webhook_repository.hpp"

namespace patrol::webhooks {

struct DispatcherParams {
  /// Deliveries sent in parallel per round; a round ends when all of them are done.
  int batch = 16;
  /// Whole request budget (resolve, connect, TLS, write, read): a slow receiver cannot
  /// hold a delivery longer than this.
  std::chrono::milliseconds timeout{10000};
  double backoff_initial_s = 5.0;  ///< wait after the first failure, seconds
  double backoff_factor = 2.0;     ///< each further failure multiplies the wait
  double backoff_max_s = 3600.0;   ///< never wait longer; retrying never stops (at least once)
  /// How often to look for due deliveries when nobody calls wake(), milliseconds.
  std::chrono::milliseconds idle_poll{1000};
  std::size_t max_response_bytes =
      std::size_t{64} * 1024;  ///< a receiver's answer is read only this far
};

/// Sends the outbox's due deliveries as signed POSTs (Standard Webhooks headers) and
/// records each outcome. 2xx is delivered; anything else, a redirect included (never
/// followed), a timeout or a refused destination, is a failure retried with backoff.
class Dispatcher {
 public:
  using Clock = std::function<double()>;  ///< Unix time, seconds

  Dispatcher(boost::asio::io_context& io, storage::WebhookRepository& repository,
             DestinationPolicy policy, DispatcherParams params, Clock now);

  /// Starts the delivery loop on the io_context; stop() ends it after the current round.
  void start();
  void stop();
  /// Looks for due deliveries now (call after queuing an event) instead of at the next poll.
  void wake();

  /// The wait after `attempts` failed attempts, seconds.
  double backoff_s(int attempts) const;

  struct Outcome {
    bool delivered = false;
    std::optional<int> status;
    std::string error;
  };
  /// One delivery attempt; exposed for tests and the webhook "test" endpoint.
  boost::asio::awaitable<Outcome> send(const storage::Delivery& delivery);

  /// Called on the dispatcher's io_context after every outbox delivery attempt (metrics,
  /// logs). Set it before start().
  void set_observer(std::function<void(const storage::Delivery&, const Outcome&)> observer) {
    observer_ = std::move(observer);
  }

 private:
  boost::asio::awaitable<void> loop();
  boost::asio::awaitable<void> deliver(storage::Delivery delivery);

  boost::asio::io_context& io_;
  storage::WebhookRepository& repository_;
  DestinationPolicy policy_;
  DispatcherParams params_;
  Clock now_;
  boost::asio::ssl::context tls_;
  boost::asio::steady_timer wakeup_;
  bool stopping_ = false;
  std::function<void(const storage::Delivery&, const Outcome&)> observer_;
};

/// The JSON body a delivery carries: {"type", "timestamp" (RFC 3339), "data"}.
std::string delivery_body(const storage::Event& event);

}  // namespace patrol::webhooks
