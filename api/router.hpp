#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "api/auth.hpp"
#include "api/http.hpp"
#include "api/limits.hpp"
#include "api/metrics.hpp"
#include "api/target.hpp"

namespace patrol::api {

/// What a route handler gets: the request, its decoded target, the `{name}` parameters of
/// the route pattern, and who is asking.
struct RouteContext {
  const Request& request;
  const Target& target;
  const Limits& limits;
  std::map<std::string, std::string> params;
  Principal principal;

  /// The path parameter `name` as a positive id; a 404 naming `what` when it is not one
  /// (an id that cannot exist is as unknown as one that does not).
  std::int64_t id(const std::string& name, const std::string& what) const;
};

using Handler = std::function<Response(RouteContext&)>;

struct Route {
  http::verb method = http::verb::get;
  /// "/api/v1/alarms/{id}": a segment in braces matches any one segment; a last
  /// "{name...}" matches the rest of the path.
  std::string pattern;
  /// Least role that may call it; nullopt for public routes (/health, the OpenAPI document).
  std::optional<storage::Role> role;
  Handler handler;
};

/// The websocket handshake the router accepted: who, and from which event on.
struct WebsocketGrant {
  Principal principal;
  std::optional<std::int64_t> since;  ///< replay events after this seq; nullopt: only new ones
};

/// The pure request -> response part of the server: finds the route, authenticates,
/// checks the role, runs the handler and turns every error into problem+json. It does
/// no I/O of its own, so tests and the fuzzer drive it without sockets.
class Router {
 public:
  Router(Authenticator& auth, TicketStore& tickets, Metrics& metrics, Limits limits);

  void add(Route route);
  const std::vector<Route>& routes() const { return routes_; }
  const Limits& limits() const { return limits_; }

  /// Answers one request; never throws.
  Response handle(const Request& req);

  /// The websocket path (`GET /api/v1/events?ticket=...&since=N`): a grant, or the
  /// problem response to send instead of upgrading.
  std::variant<WebsocketGrant, Response> accept_websocket(const Request& req,
                                                          std::size_t clients_now);
  static constexpr const char* kEventsPath = "/api/v1/events";

 private:
  Response dispatch(const Request& req, std::string& route_name);

  Authenticator& auth_;
  TicketStore& tickets_;
  Metrics& metrics_;
  Limits limits_;
  std::vector<Route> routes_;
  std::vector<std::vector<std::string>> segments_;  ///< of each route's pattern
  std::atomic<std::uint64_t> request_counter_{0};
};

/// Translates whatever a handler threw into the problem it means for the client.
Response error_response(const Request& req, std::exception_ptr error, std::uint64_t request_id);

}  // namespace patrol::api
