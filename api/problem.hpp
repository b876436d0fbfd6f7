#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "api/http.hpp"

namespace patrol::api {

/// An RFC 9457 problem: what went wrong for the client, and which of its inputs caused it.
/// Route handlers throw it; the router turns it into application/problem+json.
class ApiError : public std::runtime_error {
 public:
  /// `slug` names the problem type ("not-found", "invalid-field"); it becomes the `type`
  /// URI urn:patrold:problem:<slug>. `detail` is the human explanation.
  ApiError(http::status status, std::string slug, std::string title, const std::string& detail)
      : std::runtime_error(detail),
        status_(status),
        slug_(std::move(slug)),
        title_(std::move(title)) {}

  http::status status() const { return status_; }
  const std::string& slug() const { return slug_; }
  const std::string& title() const { return title_; }

  /// Extra headers the answer must carry (WWW-Authenticate, Retry-After, Allow).
  std::vector<std::pair<std::string, std::string>> headers;
  /// Extra members of the problem object ("field", "retry_after_s").
  nlohmann::json extensions = nlohmann::json::object();

  ApiError& with_header(std::string name, std::string value) {
    headers.emplace_back(std::move(name), std::move(value));
    return *this;
  }
  ApiError& with(const std::string& key, nlohmann::json value) {
    extensions[key] = std::move(value);
    return *this;
  }

 private:
  http::status status_;
  std::string slug_;
  std::string title_;
};

/// The problem+json answer to `req` for `error`.
Response problem_response(const Request& req, const ApiError& error);

/// Shorthands for the common problems.
ApiError bad_request(const std::string& detail);
ApiError invalid_field(const std::string& field, const std::string& detail);
ApiError not_found(const std::string& what);
ApiError conflict(const std::string& detail);
ApiError service_unavailable(const std::string& detail, int retry_after_s);

}  // namespace patrol::api
