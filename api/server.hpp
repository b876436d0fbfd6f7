#pragma once

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <filesystem>
#include <memory>
#include <optional>

#include "api/event_hub.hpp"
#include "api/router.hpp"
#include "storage/event_log.hpp"

namespace patrol::api {

struct ServerState;

/// Certificate chain and private key (PEM) for HTTPS and WSS.
struct TlsFiles {
  std::filesystem::path certificate;
  std::filesystem::path key;
};

/// The HTTP/1.1 and websocket server around a Router: one listener, a session per
/// connection that owns its own lifetime (it lives as long as an operation of it is
/// pending), the limits of the router applied to every read and write.
class Server {
 public:
  /// Throws std::runtime_error naming the file when the TLS files cannot be loaded.
  Server(boost::asio::io_context& io, Router& router, EventHub& hub, storage::EventLog& events,
         std::optional<TlsFiles> tls = std::nullopt);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds and listens; port 0 picks a free one. Throws std::runtime_error naming the
  /// address when it cannot. Returns the bound endpoint.
  boost::asio::ip::tcp::endpoint listen(const boost::asio::ip::tcp::endpoint& endpoint);
  void start();
  /// Stops accepting; connections close after the answer in flight, websocket clients
  /// are sent 1001 (going away).
  void stop();
  bool tls() const;

 private:
  std::shared_ptr<struct ServerState> state_;
};

}  // namespace patrol::api
