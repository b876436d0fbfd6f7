#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>

#include "api/http.hpp"

namespace patrol::api {

/// The body of `req` as a JSON object. 415 unless the content type is application/json;
/// 400 when the body is not JSON or nests deeper than `max_depth`; 422 when it is not an
/// object. The detail names the byte offset of a syntax error.
nlohmann::json parse_json_object(const Request& req, int max_depth);

/// Reads the members of one JSON object, naming the member in every error (422), and
/// refuses members nobody asked for: a misspelt "event_types" must not pass silently.
class JsonFields {
 public:
  explicit JsonFields(const nlohmann::json& object) : object_(object) {}

  std::string required_string(const std::string& key, std::size_t max_length);
  std::optional<std::string> optional_string(const std::string& key, std::size_t max_length);
  std::optional<bool> optional_bool(const std::string& key);
  std::optional<std::int64_t> optional_int(const std::string& key, std::int64_t min,
                                           std::int64_t max);
  /// A finite number in [min, max].
  std::optional<double> optional_number(const std::string& key, double min, double max);
  /// Any member (null counts as absent), for values with a structure of their own.
  const nlohmann::json* optional_member(const std::string& key);
  /// Throws for the first member that no accessor above asked for.
  void reject_unknown() const;

 private:
  const nlohmann::json* member(const std::string& key);
  const nlohmann::json& object_;
  std::set<std::string> known_;
};

}  // namespace patrol::api
