#include "api/problem.hpp"

#include <boost/beast/http/field.hpp>

namespace patrol::api {

namespace {

/// Client bytes (a path, a parameter) can reach a message and need not be UTF-8; they
/// are replaced (U+FFFD) rather than make the answer throw.
std::string dump(const nlohmann::json& body) {
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace

Response json_response(const Request& req, http::status status, const nlohmann::json& body) {
  return text_response(req, status, dump(body), "application/json");
}

Response text_response(const Request& req, http::status status, std::string body,
                       const std::string& content_type) {
  Response res{status, req.version()};
  res.set(http::field::server, "patrold");
  res.set(http::field::content_type, content_type);
  res.set(http::field::cache_control, "no-store");
  res.set("X-Content-Type-Options", "nosniff");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

Response problem_response(const Request& req, const ApiError& error) {
  nlohmann::json body = error.extensions;
  body["type"] = "urn:patrold:problem:" + error.slug();
  body["title"] = error.title();
  body["status"] = static_cast<int>(error.status());
  body["detail"] = error.what();
  body["instance"] = std::string(req.target().substr(0, req.target().find('?')));
  Response res = text_response(req, error.status(), dump(body), "application/problem+json");
  for (const auto& [name, value] : error.headers) res.set(name, value);
  return res;
}

ApiError bad_request(const std::string& detail) {
  return {http::status::bad_request, "bad-request", "Bad request", detail};
}

ApiError invalid_field(const std::string& field, const std::string& detail) {
  return std::move(ApiError(http::status::unprocessable_entity, "invalid-field",
                            "A field of the request is invalid", field + ": " + detail)
                       .with("field", field));
}

ApiError not_found(const std::string& what) {
  return {http::status::not_found, "not-found", "Not found", what + " does not exist"};
}

ApiError conflict(const std::string& detail) {
  return {http::status::conflict, "conflict", "Conflict with the current state", detail};
}

ApiError service_unavailable(const std::string& detail, int retry_after_s) {
  return std::move(ApiError(http::status::service_unavailable, "busy", "Service busy", detail)
                       .with_header("Retry-After", std::to_string(retry_after_s))
                       .with("retry_after_s", retry_after_s));
}

}  // namespace patrol::api
