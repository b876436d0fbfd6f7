#include "api/target.hpp"

#include <charconv>
#include <limits>

#include "api/problem.hpp"

namespace patrol::api {
namespace {

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(std::string_view text, bool plus_is_space) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    if (c == '%') {
      const int hi = i + 2 < text.size() ? hex_value(text[i + 1]) : -1;
      const int lo = i + 2 < text.size() ? hex_value(text[i + 2]) : -1;
      if (hi < 0 || lo < 0) throw bad_request("malformed percent-escape in the request target");
      c = static_cast<char>(hi * 16 + lo);
      i += 2;
    } else if (c == '+' && plus_is_space) {
      c = ' ';
    }
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      throw bad_request("control characters are not allowed in the request target");
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace

Target parse_target(std::string_view raw) {
  if (raw.empty() || raw.front() != '/') {
    throw bad_request("the request target must be a path starting with '/'");
  }
  Target t;
  const auto question = raw.find('?');
  const std::string_view path = raw.substr(0, question);
  t.path = std::string(path);
  std::size_t start = 1;
  while (start <= path.size()) {
    const auto slash = path.find('/', start);
    const auto end = slash == std::string_view::npos ? path.size() : slash;
    if (end > start) {
      std::string segment = percent_decode(path.substr(start, end - start), false);
      if (segment == "." || segment == "..") {
        throw bad_request("'.' and '..' path segments are not allowed");
      }
      t.segments.push_back(std::move(segment));
    }
    start = end + 1;
  }
  if (question == std::string_view::npos) return t;
  std::string_view query = raw.substr(question + 1);
  while (!query.empty()) {
    const auto amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    if (!pair.empty()) {
      const auto eq = pair.find('=');
      std::string key = percent_decode(pair.substr(0, eq), true);
      std::string value =
          eq == std::string_view::npos ? std::string() : percent_decode(pair.substr(eq + 1), true);
      if (!t.query.emplace(std::move(key), std::move(value)).second) {
        throw bad_request("query parameter '" + percent_decode(pair.substr(0, eq), true) +
                          "' is given twice");
      }
    }
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return t;
}

std::optional<std::int64_t> query_int(const Target& target, const std::string& name,
                                      std::int64_t min, std::int64_t max) {
  const auto it = target.query.find(name);
  if (it == target.query.end()) return std::nullopt;
  std::int64_t value = 0;
  const auto* first = it->second.data();
  const auto* last = first + it->second.size();
  const auto [ptr, ec] = std::from_chars(first, last, value);
  if (ec != std::errc() || ptr != last || value < min || value > max) {
    throw std::move(bad_request("query parameter '" + name + "' must be a whole number from " +
                                std::to_string(min) + " to " + std::to_string(max))
                        .with("parameter", name));
  }
  return value;
}

PageRequest page_request(const Target& target, const Limits& limits) {
  PageRequest page;
  page.limit = static_cast<int>(
      query_int(target, "limit", 1, limits.max_page_size).value_or(limits.default_page_size));
  page.cursor = query_int(target, "cursor", 1, std::numeric_limits<std::int64_t>::max());
  return page;
}

}  // namespace patrol::api
