#pragma once

#include <chrono>
#include <cstddef>

namespace patrol::api {

/// Every bound the API puts on what a client may send or make it hold. The defaults are
/// named here once; the daemon's configuration may override each (docs/configuration.md).
struct Limits {
  /// Largest request body, bytes. The biggest legitimate body is a scan upload's JSON
  /// metadata or a webhook subscription; raw scans arrive through the hardware, not HTTP.
  std::size_t max_body_bytes = 1 << 20;
  /// Largest request header block, bytes (Beast's default is 8 KiB as well).
  std::size_t max_header_bytes = 8 << 10;
  /// Time a client has to send one whole request once it has started, and to read the
  /// answer (slowloris bound).
  std::chrono::milliseconds read_timeout{10'000};
  /// How long a keep-alive connection may sit idle between requests.
  std::chrono::milliseconds idle_timeout{30'000};
  /// Largest websocket message a client may send (clients only send small commands).
  std::size_t max_websocket_message_bytes = 64 << 10;
  /// A websocket peer that does not answer pings within this is dropped.
  std::chrono::milliseconds websocket_idle_timeout{30'000};
  /// Events a websocket client may have queued but unsent. The queue is refilled from the
  /// event log as the client reads, so this bounds memory, not what the client gets.
  std::size_t websocket_send_queue = 256;
  /// A websocket client whose socket takes no data for this long (it stopped reading) is
  /// dropped; it resumes with ?since=N, so it loses nothing but the connection.
  std::chrono::milliseconds websocket_write_timeout{10'000};
  /// Websocket clients at once; one more is answered 503.
  std::size_t max_websocket_clients = 64;
  /// Deepest JSON nesting accepted in a request body.
  int max_json_depth = 32;
  /// Items per page when a list request gives no `limit`, and the most it may ask for.
  int default_page_size = 50;
  int max_page_size = 500;
  /// Lifetime of a websocket ticket, and how many may be outstanding at once.
  std::chrono::seconds ticket_ttl{30};
  std::size_t max_tickets = 1024;
};

}  // namespace patrol::api
