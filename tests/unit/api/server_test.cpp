#include "api/server.hpp"

#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <thread>

#include "api_fixture.hpp"
#include "storage/event_log.hpp"

namespace patrol::api {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;
using patrol::testing::ApiFixture;

/// A running server around an ApiFixture's router, on a free loopback port.
struct Served {
  explicit Served(Limits limits = {}) : fixture(true, limits), events(fixture.db) {
    server.emplace(io, fixture.router, fixture.hub, events);
    endpoint = server->listen({asio::ip::make_address("127.0.0.1"), 0});
    server->start();
    for (int i = 0; i < 2; ++i) threads.emplace_back([this] { io.run(); });
  }
  ~Served() {
    server->stop();
    io.stop();
    for (auto& t : threads) t.join();
  }

  http::response<http::string_body> send(const std::string& raw) {
    asio::io_context client;
    tcp::socket socket(client);
    socket.connect(endpoint);
    asio::write(socket, asio::buffer(raw));
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    beast::error_code ec;
    http::read(socket, buffer, res, ec);
    return res;
  }

  websocket::stream<tcp::socket> open_events(asio::io_context& client, const std::string& query) {
    websocket::stream<tcp::socket> ws(client);
    ws.next_layer().connect(endpoint);
    ws.handshake("127.0.0.1", "/api/v1/events" + query);
    return ws;
  }

  ApiFixture fixture;
  storage::EventLog events;
  asio::io_context io;
  std::optional<Server> server;
  tcp::endpoint endpoint;
  std::vector<std::thread> threads;
};

TEST(Server, AnswersAndKeepsServingAfterLimitsAreBroken) {
  Limits limits;
  limits.max_body_bytes = 1024;
  limits.max_header_bytes = 2048;
  Served s(limits);

  const std::string big(4096, 'x');
  auto res = s.send(
      "POST /api/v1/webhooks HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: " +
      std::to_string(big.size()) + "\r\n\r\n" + big);
  EXPECT_EQ(res.result(), http::status::payload_too_large);
  EXPECT_EQ(res[http::field::content_type], "application/problem+json");

  res = s.send("GET /health HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(4096, 'a') + "\r\n\r\n");
  EXPECT_EQ(res.result(), http::status::request_header_fields_too_large);

  res = s.send("NOT HTTP AT ALL\r\n\r\n");
  EXPECT_EQ(res.result(), http::status::bad_request);

  res = s.send("GET /health HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(res.result(), http::status::ok);
}

TEST(Server, WebsocketReplaysSinceThenStreamsLive) {
  Served s;
  std::vector<std::int64_t> seqs;
  for (int i = 0; i < 5; ++i) seqs.push_back(s.events.append("test.event", {{"i", i}}, 1.0).seq);

  asio::io_context client;
  auto ws = s.open_events(client, "?since=" + std::to_string(seqs[1]));
  beast::flat_buffer buffer;
  for (int i = 2; i < 5; ++i) {
    ws.read(buffer);
    const auto frame = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
    buffer.consume(buffer.size());
    EXPECT_EQ(frame["seq"], seqs[static_cast<std::size_t>(i)]);
    EXPECT_EQ(frame["data"]["i"], i);
  }
  const auto live = s.events.append("alarm.raised", {{"id", 1}}, 2.0).seq;
  s.fixture.hub.wake_all();
  ws.read(buffer);
  const auto frame = nlohmann::json::parse(beast::buffers_to_string(buffer.data()));
  EXPECT_EQ(frame["seq"], live);
  EXPECT_EQ(frame["type"], "alarm.raised");
  ws.close(websocket::close_code::normal);
}

TEST(Server, WebsocketClientThatStopsReadingIsDropped) {
  Limits limits;
  limits.websocket_write_timeout = std::chrono::milliseconds(300);
  limits.websocket_send_queue = 8;
  Served s(limits);
  // Enough bytes to fill both sockets' buffers: ~12 MB of events (loopback send buffers grow to 4
  // MB).
  const nlohmann::json payload{{"pad", std::string(4000, 'p')}};
  s.fixture.db.write([&](SQLite::Database& tx) {
    for (int i = 0; i < 3000; ++i) storage::EventLog::append(tx, "test.bulk", payload, 1.0);
  });

  asio::io_context client;
  auto stalled = s.open_events(client, "?since=0");
  stalled.next_layer().set_option(asio::socket_base::receive_buffer_size(4096));
  auto reader = s.open_events(client, "?since=0");
  s.fixture.hub.wake_all();

  // The reading client gets every event in order while the other one stalls.
  beast::flat_buffer buffer;
  std::int64_t last = 0;
  for (int i = 0; i < 3000; ++i) {
    reader.read(buffer);
    const auto seq =
        nlohmann::json::parse(beast::buffers_to_string(buffer.data()))["seq"].get<std::int64_t>();
    buffer.consume(buffer.size());
    ASSERT_EQ(seq, last + 1);
    last = seq;
  }
  for (int i = 0; i < 100 && s.fixture.hub.dropped() == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(s.fixture.hub.dropped(), 1U);
  EXPECT_EQ(s.fixture.hub.size(), 1U);
}

}  // namespace
}  // namespace patrol::api
