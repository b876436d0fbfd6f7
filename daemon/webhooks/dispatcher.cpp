#include "daemon/webhooks/dispatcher.hpp"

#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/ssl/host_name_verification.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl/ssl_stream.hpp>
#include <cmath>
#include <ctime>
#include <memory>

#include "daemon/webhooks/signature.hpp"

namespace patrol::webhooks {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using asio::ip::tcp;

namespace {

std::string rfc3339(double unix_s) {
  const auto t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

/// Writes the request and reads the answer on any stream (plain or TLS).
template <typename Stream>
asio::awaitable<Dispatcher::Outcome> exchange(Stream& stream,
                                              const http::request<http::string_body>& request,
                                              std::size_t max_response_bytes) {
  co_await http::async_write(stream, request, asio::use_awaitable);
  beast::flat_buffer buffer;
  http::response_parser<http::string_body> parser;
  parser.body_limit(max_response_bytes);
  co_await http::async_read(stream, buffer, parser, asio::use_awaitable);
  const int status = static_cast<int>(parser.get().result_int());
  Dispatcher::Outcome out{status >= 200 && status < 300, status, {}};
  if (!out.delivered) {
    out.error = status >= 300 && status < 400 ? "receiver answered a redirect (not followed)"
                                              : "receiver answered HTTP " + std::to_string(status);
  }
  co_return out;
}

}  // namespace

std::string delivery_body(const storage::Event& event) {
  const nlohmann::json body{
      {"type", event.type}, {"timestamp", rfc3339(event.created_at)}, {"data", event.payload}};
  return body.dump();
}

Dispatcher::Dispatcher(asio::io_context& io, storage::WebhookRepository& repository,
                       DestinationPolicy policy, DispatcherParams params, Clock now)
    : io_(io),
      repository_(repository),
      policy_(std::move(policy)),
      params_(params),
      now_(std::move(now)),
      tls_(asio::ssl::context::tls_client),
      wakeup_(io) {
  tls_.set_default_verify_paths();
  tls_.set_verify_mode(asio::ssl::verify_peer);
}

double Dispatcher::backoff_s(int attempts) const {
  if (attempts <= 0) return 0.0;
  const double wait = params_.backoff_initial_s * std::pow(params_.backoff_factor, attempts - 1);
  return std::min(wait, params_.backoff_max_s);
}

void Dispatcher::start() {
  stopping_ = false;
  asio::co_spawn(io_, loop(), asio::detached);
}

void Dispatcher::stop() {
  asio::post(io_, [this] {
    stopping_ = true;
    wakeup_.cancel();
  });
}

void Dispatcher::wake() {
  asio::post(io_, [this] { wakeup_.cancel(); });
}

asio::awaitable<void> Dispatcher::loop() {
  while (!stopping_) {
    std::vector<storage::Delivery> due;
    try {
      due = repository_.due(now_(), params_.batch);
    } catch (const std::exception&) {
      due.clear();  // storage trouble: try again at the next poll
    }
    // Send the round in parallel and wait for all of it: a row is never in flight twice.
    auto pending = std::make_shared<std::size_t>(due.size());
    asio::steady_timer done(io_, asio::steady_timer::time_point::max());
    for (auto& d : due) {
      asio::co_spawn(io_, deliver(std::move(d)), [pending, &done](std::exception_ptr) {
        if (--*pending == 0) done.cancel();
      });
    }
    if (!due.empty()) {
      boost::system::error_code ec;
      co_await done.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    }
    if (static_cast<int>(due.size()) == params_.batch) continue;  // more may be due
    wakeup_.expires_after(params_.idle_poll);
    boost::system::error_code ec;
    co_await wakeup_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
  }
}

asio::awaitable<void> Dispatcher::deliver(storage::Delivery delivery) {
  const Outcome out = co_await send(delivery);
  if (observer_) observer_(delivery, out);
  try {
    if (out.delivered) {
      repository_.mark_delivered(delivery.id, *out.status, now_());
    } else {
      repository_.mark_failed(delivery.id, out.error, out.status,
                              now_() + backoff_s(delivery.attempts + 1));
    }
  } catch (const std::exception&) {
    // Not recorded: the row stays due and is sent again (at least once, never lost).
  }
}

asio::awaitable<Dispatcher::Outcome> Dispatcher::send(const storage::Delivery& delivery) {
  Outcome out;
  try {
    const Url url = parse_url(delivery.url);
    const Signer signer(delivery.secret);
    const std::string body = delivery_body(delivery.event);
    const std::string id = "evt_" + std::to_string(delivery.event.seq);
    const auto timestamp = static_cast<std::int64_t>(now_());

    http::request<http::string_body> request{http::verb::post, url.target, 11};
    request.set(http::field::host, url.host);
    request.set(http::field::user_agent, "patrold-webhooks/1");
    request.set(http::field::content_type, "application/json");
    request.set("webhook-id", id);
    request.set("webhook-timestamp", std::to_string(timestamp));
    request.set("webhook-signature", signer.sign(id, timestamp, body));
    request.body() = body;
    request.prepare_payload();

    // One deadline for everything: the resolver is cancelled by a timer, the stream by
    // its own expiry, both from the same instant.
    const auto deadline = std::chrono::steady_clock::now() + params_.timeout;
    tcp::resolver resolver(io_);
    asio::steady_timer resolve_deadline(io_, deadline);
    resolve_deadline.async_wait([&resolver](boost::system::error_code ec) {
      if (!ec) resolver.cancel();
    });
    const auto results =
        co_await resolver.async_resolve(url.host, std::to_string(url.port), asio::use_awaitable);
    resolve_deadline.cancel();
    std::vector<asio::ip::address> resolved;
    for (const auto& r : results) resolved.push_back(r.endpoint().address());
    std::vector<tcp::endpoint> endpoints;
    for (const auto& a : policy_.permitted(url, resolved)) endpoints.emplace_back(a, url.port);

    beast::tcp_stream tcp_stream(io_);
    tcp_stream.expires_at(deadline);
    co_await tcp_stream.async_connect(endpoints, asio::use_awaitable);
    if (!url.tls) {
      out = co_await exchange(tcp_stream, request, params_.max_response_bytes);
    } else {
      beast::ssl_stream<beast::tcp_stream> tls_stream(std::move(tcp_stream), tls_);
      // SSL_set_tlsext_host_name is a macro with a C cast; this is what it expands to.
      if (SSL_ctrl(tls_stream.native_handle(), SSL_CTRL_SET_TLSEXT_HOSTNAME,
                   TLSEXT_NAMETYPE_host_name, const_cast<char*>(url.host.c_str())) != 1) {
        throw std::runtime_error("cannot set TLS server name");
      }
      tls_stream.set_verify_callback(asio::ssl::host_name_verification(url.host));
      co_await tls_stream.async_handshake(asio::ssl::stream_base::client, asio::use_awaitable);
      out = co_await exchange(tls_stream, request, params_.max_response_bytes);
    }
  } catch (const DestinationRefused& e) {
    out = {false, std::nullopt, e.what()};
  } catch (const boost::system::system_error& e) {
    const bool timed_out =
        e.code() == beast::error::timeout || e.code() == asio::error::operation_aborted;
    out = {false, std::nullopt,
           timed_out ? "timed out after " + std::to_string(params_.timeout.count()) + " ms"
                     : e.code().message()};
  } catch (const std::exception& e) {
    out = {false, std::nullopt, e.what()};
  }
  co_return out;
}

}  // namespace patrol::webhooks
