#include "api/router.hpp"

#include <boost/beast/http/field.hpp>
#include <charconv>
#include <utility>

#include "api/log.hpp"
#include "api/problem.hpp"
#include "storage/storage_error.hpp"

namespace patrol::api {
namespace {

std::vector<std::string> pattern_segments(const std::string& pattern) {
  std::vector<std::string> out;
  std::size_t start = 1;
  while (start <= pattern.size()) {
    const auto slash = pattern.find('/', start);
    const auto end = slash == std::string::npos ? pattern.size() : slash;
    if (end > start) out.push_back(pattern.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

bool is_parameter(const std::string& p) {
  return p.size() > 2 && p.front() == '{' && p.back() == '}';
}

bool is_rest_parameter(const std::string& p) { return is_parameter(p) && p.ends_with("...}"); }

/// Matches decoded segments against a pattern; a last "{name...}" takes one or more
/// segments (joined with '/').
bool match(const std::vector<std::string>& pattern, const std::vector<std::string>& segments,
           std::map<std::string, std::string>& params) {
  const bool rest = !pattern.empty() && is_rest_parameter(pattern.back());
  if (rest ? segments.size() < pattern.size() : segments.size() != pattern.size()) return false;
  std::map<std::string, std::string> found;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    const std::string& p = pattern[i];
    if (rest && i + 1 == pattern.size()) {
      std::string joined;
      for (std::size_t k = i; k < segments.size(); ++k) joined += (k > i ? "/" : "") + segments[k];
      found[p.substr(1, p.size() - 5)] = joined;
    } else if (is_parameter(p)) {
      found[p.substr(1, p.size() - 2)] = segments[i];
    } else if (p != segments[i]) {
      return false;
    }
  }
  params = std::move(found);
  return true;
}

ApiError from_storage(const storage::StorageError& e) {
  using K = storage::StorageErrorKind;
  switch (e.kind()) {
    case K::kNotFound:
      return {http::status::not_found, "not-found", "Not found", e.what()};
    case K::kConstraint:
    case K::kOutdated:
      return conflict(e.what());
    case K::kBusy:
      return service_unavailable(std::string("the database is busy: ") + e.what(), 1);
    case K::kDiskFull:
      return {http::status::insufficient_storage, "disk-full", "Disk full",
              std::string("the state directory is full; nothing was stored: ") + e.what()};
    case K::kReadOnly:
      return {http::status::service_unavailable, "read-only", "Storage is read-only",
              std::string("the database cannot be written: ") + e.what()};
    default:
      return {http::status::internal_server_error, "storage", "Storage failure", e.what()};
  }
}

}  // namespace

std::int64_t RouteContext::id(const std::string& name, const std::string& what) const {
  const std::string& text = params.at(name);
  std::int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size() || value <= 0) {
    throw not_found(what + " '" + text + "'");
  }
  return value;
}

Router::Router(Authenticator& auth, TicketStore& tickets, Metrics& metrics, Limits limits)
    : auth_(auth), tickets_(tickets), metrics_(metrics), limits_(limits) {
  metrics_.describe("patrol_http_requests_total", Metrics::Type::kCounter,
                    "HTTP requests answered, by method, route pattern and status");
  metrics_.describe("patrol_http_request_duration_seconds", Metrics::Type::kHistogram,
                    "Time to answer an HTTP request (handler only), by route pattern",
                    Metrics::default_seconds_buckets());
}

void Router::add(Route route) {
  segments_.push_back(pattern_segments(route.pattern));
  routes_.push_back(std::move(route));
}

Response error_response(const Request& req, std::exception_ptr error, std::uint64_t request_id) {
  try {
    std::rethrow_exception(std::move(error));
  } catch (const ApiError& e) {
    return problem_response(req, e);
  } catch (const storage::StorageError& e) {
    const ApiError api = from_storage(e);
    if (api.status() >= http::status::internal_server_error) {
      logger()->error("request {} {} failed in storage ({}): {}", request_id,
                      std::string(req.target().substr(0, req.target().find('?'))),
                      storage::to_string(e.kind()), e.what());
    }
    return problem_response(req, api);
  } catch (const std::exception& e) {
    logger()->error("request {} {} failed: {}", request_id,
                    std::string(req.target().substr(0, req.target().find('?'))), e.what());
    return problem_response(
        req, ApiError(http::status::internal_server_error, "internal", "Internal error",
                      "the daemon failed to answer; its log has the cause "
                      "under request id " +
                          std::to_string(request_id)));
  }
}

Response Router::handle(const Request& req) {
  const auto start = std::chrono::steady_clock::now();
  const std::uint64_t request_id = ++request_counter_;
  std::string route_name = "unmatched";
  Response res;
  try {
    res = dispatch(req, route_name);
  } catch (...) {
    res = error_response(req, std::current_exception(), request_id);
  }
  res.set("X-Request-Id", std::to_string(request_id));
  if (req.method() == http::verb::head) {
    // The headers of the GET, Content-Length included, without its body.
    const std::size_t length = res.body().size();
    res.body().clear();
    res.content_length(length);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  metrics_.increment("patrol_http_requests_total",
                     {{"method", std::string(http::to_string(req.method()))},
                      {"route", route_name},
                      {"status", std::to_string(res.result_int())}});
  metrics_.observe("patrol_http_request_duration_seconds", {{"route", route_name}}, seconds);
  return res;
}

Response Router::dispatch(const Request& req, std::string& route_name) {
  const Target target = parse_target(to_std(req.target()));
  // HEAD is a GET whose body handle() drops (RFC 9110, 9.3.2): every GET route answers it.
  const http::verb method = req.method() == http::verb::head ? http::verb::get : req.method();
  std::vector<std::string> allowed;
  for (std::size_t r = 0; r < routes_.size(); ++r) {
    const Route& route = routes_[r];
    std::map<std::string, std::string> params;
    if (!match(segments_[r], target.segments, params)) continue;
    if (route.method != method) {
      allowed.emplace_back(http::to_string(route.method));
      if (route.method == http::verb::get) allowed.emplace_back(http::to_string(http::verb::head));
      continue;
    }
    route_name = route.pattern;
    RouteContext ctx{req, target, limits_, std::move(params), {}};
    if (route.role) {
      ctx.principal = auth_.authenticate(req);
      Authenticator::require(ctx.principal, *route.role);
    }
    return route.handler(ctx);
  }
  if (!allowed.empty()) {
    std::string allow;
    for (const auto& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
    throw std::move(ApiError(http::status::method_not_allowed, "method-not-allowed",
                             "Method not allowed",
                             std::string(http::to_string(req.method())) + " is not allowed on " +
                                 target.path + " (allowed: " + allow + ")")
                        .with_header("Allow", allow));
  }
  throw not_found("the resource " + target.path);
}

std::variant<WebsocketGrant, Response> Router::accept_websocket(const Request& req,
                                                                std::size_t clients_now) {
  const std::uint64_t request_id = ++request_counter_;
  try {
    const Target target = parse_target(to_std(req.target()));
    if (target.path != kEventsPath) throw not_found("the websocket " + target.path);
    if (target.query.count("token") != 0 || target.query.count("access_token") != 0) {
      throw bad_request(
          "a token must never be put in a URL; get a ticket with POST /api/v1/events/tickets");
    }
    WebsocketGrant grant;
    const auto ticket = target.query.find("ticket");
    if (ticket != target.query.end()) {
      auto principal = tickets_.redeem(ticket->second, TicketStore::Clock::now());
      if (!principal) {
        throw std::move(ApiError(http::status::unauthorized, "unauthorized",
                                 "Authentication required",
                                 "the websocket ticket is unknown, used or expired")
                            .with_header("WWW-Authenticate",
                                         "Bearer realm=\"patrold\", error=\"invalid_token\""));
      }
      grant.principal = *principal;
    } else {
      // No ticket: only the unauthenticated default (or a non-browser client sending its
      // token in the Authorization header) gets in.
      grant.principal = auth_.authenticate(req);
    }
    Authenticator::require(grant.principal, storage::Role::kViewer);
    grant.since = query_int(target, "since", 0, std::numeric_limits<std::int64_t>::max());
    if (clients_now >= limits_.max_websocket_clients) {
      throw service_unavailable("too many websocket clients (" +
                                    std::to_string(limits_.max_websocket_clients) +
                                    "); try again later",
                                5);
    }
    return grant;
  } catch (...) {
    Response res = error_response(req, std::current_exception(), request_id);
    res.set("X-Request-Id", std::to_string(request_id));
    metrics_.increment(
        "patrol_http_requests_total",
        {{"method", "GET"}, {"route", kEventsPath}, {"status", std::to_string(res.result_int())}});
    return res;
  }
}

}  // namespace patrol::api
