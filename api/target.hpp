#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "api/limits.hpp"

namespace patrol::api {

/// A request target split into decoded path segments and query parameters.
struct Target {
  std::string path;                          ///< as sent, without the query
  std::vector<std::string> segments;         ///< percent-decoded, empty ones dropped
  std::map<std::string, std::string> query;  ///< percent-decoded; '+' is a space
};

/// Parses an origin-form target ("/a/b?x=1"). Throws a 400 ApiError for anything else,
/// for malformed percent-escapes, for NUL or control bytes, and for "." or ".." segments
/// (sent raw or encoded), so no handler ever sees a path that climbs.
Target parse_target(std::string_view target);

/// `limit` and `cursor` of a list request, checked against the limits.
struct PageRequest {
  int limit = 50;
  std::optional<std::int64_t> cursor;
};
PageRequest page_request(const Target& target, const Limits& limits);

/// A query parameter as a whole number in [min, max]; a 400 ApiError naming it otherwise.
std::optional<std::int64_t> query_int(const Target& target, const std::string& name,
                                      std::int64_t min, std::int64_t max);

}  // namespace patrol::api
