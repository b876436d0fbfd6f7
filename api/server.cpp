#include "api/server.hpp"

#include <array>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <deque>
#include <stdexcept>
#include <type_traits>

#include "api/log.hpp"
#include "api/problem.hpp"

namespace patrol::api {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

struct ServerState {
  ServerState(asio::io_context& io_, Router& router_, EventHub& hub_, storage::EventLog& events_)
      : io(io_), router(router_), hub(hub_), events(events_), acceptor(asio::make_strand(io_)) {}
  asio::io_context& io;
  Router& router;
  EventHub& hub;
  storage::EventLog& events;
  std::optional<asio::ssl::context> ssl;
  tcp::acceptor acceptor;
  std::atomic<bool> stopping{false};

  const Limits& limits() const { return router.limits(); }
};

namespace {

using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;
template <class Stream>
constexpr bool kIsTls = std::is_same_v<Stream, TlsStream>;

/// A TLS handshake or a websocket opening handshake must complete within this.
constexpr std::chrono::seconds kHandshakeTimeout{10};
/// How long a closing connection keeps reading (and dropping) what the client still sends.
constexpr std::chrono::seconds kLinger{2};
/// Events read from the log per refill of a websocket client's queue.
constexpr std::size_t kRefillBatch = 64;
/// Pause before accepting again after the acceptor failed (e.g. out of descriptors).
constexpr std::chrono::milliseconds kAcceptRetry{100};

std::string event_frame(const storage::Event& e) {
  return nlohmann::json{
      {"seq", e.seq}, {"type", e.type}, {"created_at", e.created_at}, {"data", e.payload}}
      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

/// One websocket client of the event stream. It keeps at most `websocket_send_queue`
/// frames and refills them from the event log as writes complete, so memory is bounded
/// whatever the client does; a write that makes no progress for the write timeout means
/// the client stopped reading, and it is dropped.
template <class Stream>
class WebsocketSession : public EventSubscriber,
                         public std::enable_shared_from_this<WebsocketSession<Stream>> {
 public:
  WebsocketSession(Stream&& stream, std::shared_ptr<ServerState> state, WebsocketGrant grant)
      : ws_(std::move(stream)),
        state_(std::move(state)),
        grant_(std::move(grant)),
        write_deadline_(ws_.get_executor()) {}

  ~WebsocketSession() override { leave(); }

  void run(Request req) {
    beast::get_lowest_layer(ws_).expires_never();  // the websocket has its own timeouts
    websocket::stream_base::timeout timeouts{};
    timeouts.handshake_timeout = kHandshakeTimeout;
    timeouts.idle_timeout = state_->limits().websocket_idle_timeout;
    timeouts.keep_alive_pings = true;
    ws_.set_option(timeouts);
    ws_.read_message_max(state_->limits().max_websocket_message_bytes);
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "patrold"); }));
    req_ = std::move(req);
    ws_.async_accept(
        req_, beast::bind_front_handler(&WebsocketSession::on_accept, this->shared_from_this()));
  }

  void wake() override {
    if (wake_pending_.exchange(true)) return;  // one refill per burst of commits
    asio::post(ws_.get_executor(), [self = this->shared_from_this()] {
      self->wake_pending_ = false;
      self->refill();
    });
  }

  void close_going_away() override {
    asio::post(ws_.get_executor(), [self = this->shared_from_this()] {
      if (self->closing_ || !self->open_) return;
      self->closing_ = true;
      self->ws_.async_close(websocket::close_code::going_away, [self](beast::error_code) {});
    });
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) return;
    open_ = true;
    if (!state_->hub.join(this->shared_from_this(), state_->limits().max_websocket_clients)) {
      closing_ = true;
      ws_.async_close(websocket::close_reason(websocket::close_code::try_again_later,
                                              "too many websocket clients"),
                      [self = this->shared_from_this()](beast::error_code) {});
      return;
    }
    joined_ = true;
    try {
      last_queued_ = grant_.since ? *grant_.since : state_->events.last_seq();
    } catch (const std::exception& e) {
      logger()->warn("websocket client cannot read the event log: {}", e.what());
    }
    refill();
    do_read();
  }

  void do_read() {
    ws_.async_read(buffer_,
                   beast::bind_front_handler(&WebsocketSession::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec) {
      open_ = false;
      leave();
      return;
    }
    // Clients send nothing the server acts on yet; reading keeps pings and the close
    // handshake flowing, and read_message_max bounds what a client can make us hold.
    buffer_.consume(buffer_.size());
    do_read();
  }

  void leave() {
    if (!joined_) return;
    joined_ = false;
    state_->hub.leave(this);
  }

  void refill() {
    if (closing_ || !open_) return;
    const std::size_t limit = state_->limits().websocket_send_queue;
    try {
      while (queue_.size() < limit) {
        const std::size_t want = std::min(limit - queue_.size(), kRefillBatch);
        const auto events = state_->events.since(last_queued_, static_cast<int>(want));
        for (const auto& e : events) {
          queue_.push_back(event_frame(e));
          last_queued_ = e.seq;
        }
        if (events.size() < want) break;
      }
    } catch (const std::exception& e) {
      logger()->warn("websocket client cannot read the event log: {}", e.what());
    }
    if (!writing_ && !queue_.empty()) do_write();
  }

  void do_write() {
    writing_ = true;
    write_deadline_.expires_after(state_->limits().websocket_write_timeout);
    write_deadline_.async_wait([self = this->shared_from_this()](beast::error_code ec) {
      if (ec) return;  // the write finished first
      self->drop_slow_client();
    });
    ws_.text(true);
    ws_.async_write(
        asio::buffer(queue_.front()),
        beast::bind_front_handler(&WebsocketSession::on_write, this->shared_from_this()));
  }

  void on_write(beast::error_code ec, std::size_t) {
    write_deadline_.cancel();
    writing_ = false;
    if (ec) {
      open_ = false;
      leave();
      return;
    }
    queue_.pop_front();
    refill();
  }

  void drop_slow_client() {
    logger()->warn("dropping websocket client '{}': it read nothing for {} ms ({} events queued)",
                   grant_.principal.name, state_->limits().websocket_write_timeout.count(),
                   queue_.size());
    state_->hub.count_drop();
    closing_ = true;
    queue_.clear();
    leave();
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ignored);
    beast::get_lowest_layer(ws_).socket().close(ignored);
  }

  websocket::stream<Stream> ws_;
  std::shared_ptr<ServerState> state_;
  WebsocketGrant grant_;
  Request req_;
  beast::flat_buffer buffer_;
  std::deque<std::string> queue_;
  std::int64_t last_queued_ = 0;
  asio::steady_timer write_deadline_;
  std::atomic<bool> wake_pending_{false};
  bool writing_ = false;
  bool open_ = false;
  bool closing_ = false;
  bool joined_ = false;
};

/// One HTTP connection: reads requests with the limits, answers through the router,
/// hands a websocket upgrade over to a WebsocketSession.
template <class Stream>
class HttpSession : public std::enable_shared_from_this<HttpSession<Stream>> {
 public:
  HttpSession(tcp::socket&& socket, std::shared_ptr<ServerState> state)
      : stream_(make_stream(std::move(socket), *state)), state_(std::move(state)) {}

  void run() {
    asio::dispatch(stream_.get_executor(),
                   beast::bind_front_handler(&HttpSession::start, this->shared_from_this()));
  }

 private:
  static Stream make_stream(tcp::socket&& socket, ServerState& state) {
    if constexpr (kIsTls<Stream>) {
      return Stream(beast::tcp_stream(std::move(socket)), *state.ssl);
    } else {
      (void)state;
      return Stream(std::move(socket));
    }
  }

  void start() {
    if constexpr (kIsTls<Stream>) {
      beast::get_lowest_layer(stream_).expires_after(kHandshakeTimeout);
      stream_.async_handshake(
          asio::ssl::stream_base::server,
          beast::bind_front_handler(&HttpSession::on_handshake, this->shared_from_this()));
    } else {
      do_read();
    }
  }

  void on_handshake(beast::error_code ec) {
    if (ec) return;
    do_read();
  }

  void do_read() {
    const Limits& limits = state_->limits();
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(limits.max_header_bytes));
    parser_->body_limit(limits.max_body_bytes);
    beast::get_lowest_layer(stream_).expires_after(first_ ? limits.read_timeout
                                                          : limits.idle_timeout);
    http::async_read(stream_, buffer_, *parser_,
                     beast::bind_front_handler(&HttpSession::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec == http::error::end_of_stream) return do_close();
    if (ec) return answer_read_error(ec);
    first_ = false;
    Request req = parser_->release();
    if (websocket::is_upgrade(req)) {
      auto decision = state_->router.accept_websocket(req, state_->hub.size());
      if (auto* grant = std::get_if<WebsocketGrant>(&decision)) {
        std::make_shared<WebsocketSession<Stream>>(std::move(stream_), state_, std::move(*grant))
            ->run(std::move(req));
        return;
      }
      return send(std::move(std::get<Response>(decision)));
    }
    send(state_->router.handle(req));
  }

  /// A request that broke a limit or the grammar still gets a problem+json answer (when
  /// its header was readable), then the connection closes: the rest of it is unread.
  void answer_read_error(beast::error_code ec) {
    std::optional<ApiError> problem;
    const Limits& limits = state_->limits();
    if (ec == http::error::body_limit) {
      problem =
          ApiError(http::status::payload_too_large, "payload-too-large", "Body too large",
                   "the body is larger than " + std::to_string(limits.max_body_bytes) + " bytes");
    } else if (ec == http::error::header_limit) {
      problem = ApiError(
          http::status::request_header_fields_too_large, "header-too-large", "Header too large",
          "the header is larger than " + std::to_string(limits.max_header_bytes) + " bytes");
    } else if (ec.category() == http::make_error_code(http::error::bad_method).category() &&
               ec != http::error::partial_message) {
      problem = bad_request("the request is not valid HTTP/1.1: " + ec.message());
    }
    if (!problem) return;  // timeout, reset, partial message: nobody to answer
    Request req =
        parser_->is_header_done() ? parser_->release() : Request{http::verb::get, "/", 11};
    req.keep_alive(false);
    send(problem_response(req, *problem));
  }

  void send(Response res) {
    if (state_->stopping) res.keep_alive(false);
    response_ = std::make_shared<Response>(std::move(res));
    beast::get_lowest_layer(stream_).expires_after(state_->limits().read_timeout);
    http::async_write(stream_, *response_,
                      beast::bind_front_handler(&HttpSession::on_write, this->shared_from_this(),
                                                !response_->keep_alive()));
  }

  void on_write(bool close, beast::error_code ec, std::size_t) {
    if (ec) return;
    response_.reset();
    if (close) return do_close();
    do_read();
  }

  void do_close() {
    if constexpr (kIsTls<Stream>) {
      beast::get_lowest_layer(stream_).expires_after(kHandshakeTimeout);
      stream_.async_shutdown([self = this->shared_from_this()](beast::error_code) {});
    } else {
      beast::error_code ignored;
      stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      // Lingering close: a client still sending the body we refused would get a reset
      // (and lose our answer) if the socket closed with its bytes unread; read and drop
      // them until it finishes or the deadline passes.
      stream_.expires_after(kLinger);
      linger();
    }
  }

  void linger() {
    stream_.async_read_some(asio::buffer(discard_),
                            [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                              if (!ec) self->linger();
                            });
  }

  Stream stream_;
  std::shared_ptr<ServerState> state_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<Response> response_;
  std::array<char, 4096> discard_{};
  bool first_ = true;
};

void do_accept(const std::shared_ptr<ServerState>& state) {
  state->acceptor.async_accept(
      asio::make_strand(state->io), [state](beast::error_code ec, tcp::socket socket) {
        if (ec == asio::error::operation_aborted || !state->acceptor.is_open()) return;
        if (ec) {
          logger()->warn("accept failed: {}; retrying", ec.message());
          auto timer =
              std::make_shared<asio::steady_timer>(state->acceptor.get_executor(), kAcceptRetry);
          timer->async_wait([state, timer](beast::error_code) { do_accept(state); });
          return;
        }
        beast::error_code ignored;
        socket.set_option(tcp::no_delay(true), ignored);
        if (state->ssl) {
          std::make_shared<HttpSession<TlsStream>>(std::move(socket), state)->run();
        } else {
          std::make_shared<HttpSession<PlainStream>>(std::move(socket), state)->run();
        }
        do_accept(state);
      });
}

}  // namespace

Server::Server(asio::io_context& io, Router& router, EventHub& hub, storage::EventLog& events,
               std::optional<TlsFiles> tls)
    : state_(std::make_shared<ServerState>(io, router, hub, events)) {
  if (!tls) return;
  auto& ctx = state_->ssl.emplace(asio::ssl::context::tls_server);
  SSL_CTX_set_min_proto_version(ctx.native_handle(), TLS1_2_VERSION);
  try {
    ctx.use_certificate_chain_file(tls->certificate.string());
  } catch (const boost::system::system_error& e) {
    throw std::runtime_error(tls->certificate.string() +
                             ": cannot load the TLS certificate chain: " + e.code().message());
  }
  try {
    ctx.use_private_key_file(tls->key.string(), asio::ssl::context::pem);
  } catch (const boost::system::system_error& e) {
    throw std::runtime_error(tls->key.string() +
                             ": cannot load the TLS private key: " + e.code().message());
  }
}

Server::~Server() {
  beast::error_code ignored;
  state_->acceptor.close(ignored);
}

tcp::endpoint Server::listen(const tcp::endpoint& endpoint) {
  auto& acceptor = state_->acceptor;
  beast::error_code ec;
  const std::string where = endpoint.address().to_string() + ":" + std::to_string(endpoint.port());
  if (acceptor.open(endpoint.protocol(), ec) ||
      acceptor.set_option(asio::socket_base::reuse_address(true), ec) ||
      acceptor.bind(endpoint, ec) ||
      acceptor.listen(asio::socket_base::max_listen_connections, ec)) {
    throw std::runtime_error("cannot listen on " + where + ": " + ec.message());
  }
  return acceptor.local_endpoint();
}

void Server::start() { do_accept(state_); }

void Server::stop() {
  state_->stopping = true;
  asio::post(state_->acceptor.get_executor(), [state = state_] {
    beast::error_code ignored;
    state->acceptor.close(ignored);
  });
  state_->hub.close_all();
}

bool Server::tls() const { return state_->ssl.has_value(); }

}  // namespace patrol::api
