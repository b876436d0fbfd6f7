#include "api/json_input.hpp"

#include <boost/beast/http/field.hpp>

#include "api/problem.hpp"

namespace patrol::api {
namespace {

struct TooDeep {};

bool is_json_content_type(std::string_view type) {
  const auto semicolon = type.find(';');
  std::string base(type.substr(0, semicolon));
  while (!base.empty() && base.back() == ' ') base.pop_back();
  for (auto& c : base) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return base == "application/json";
}

}  // namespace

nlohmann::json parse_json_object(const Request& req, int max_depth) {
  if (!is_json_content_type(to_std(req[http::field::content_type]))) {
    throw ApiError(http::status::unsupported_media_type, "unsupported-media-type",
                   "Unsupported media type", "the body must be application/json");
  }
  nlohmann::json parsed;
  try {
    // The callback sees the depth of every value as it is parsed, so a deeply nested
    // body is refused before it is built (nlohmann's parser is iterative, but the tree
    // it builds would still cost memory and a recursive walk).
    parsed = nlohmann::json::parse(
        req.body(), [max_depth](int depth, nlohmann::json::parse_event_t, nlohmann::json&) {
          if (depth > max_depth) throw TooDeep{};
          return true;
        });
  } catch (const TooDeep&) {
    throw bad_request("the JSON body nests deeper than " + std::to_string(max_depth) + " levels");
  } catch (const nlohmann::json::exception& e) {
    // parse_error for bad syntax, out_of_range for a number too large for a double
    // (found by fuzzing: it escaped as an uncaught exception).
    throw bad_request("the body is not valid JSON: " + std::string(e.what()));
  }
  if (!parsed.is_object()) {
    throw ApiError(http::status::unprocessable_entity, "invalid-body", "Invalid body",
                   std::string("the body must be a JSON object, not ") + parsed.type_name());
  }
  return parsed;
}

const nlohmann::json* JsonFields::member(const std::string& key) {
  known_.insert(key);
  const auto it = object_.find(key);
  if (it == object_.end() || it->is_null()) return nullptr;
  return &*it;
}

std::string JsonFields::required_string(const std::string& key, std::size_t max_length) {
  auto value = optional_string(key, max_length);
  if (!value) throw invalid_field(key, "is required");
  return *value;
}

std::optional<std::string> JsonFields::optional_string(const std::string& key,
                                                       std::size_t max_length) {
  const nlohmann::json* v = member(key);
  if (v == nullptr) return std::nullopt;
  if (!v->is_string()) {
    throw invalid_field(key, std::string("must be a string, not ") + v->type_name());
  }
  auto s = v->get<std::string>();
  if (s.size() > max_length) {
    throw invalid_field(key, "is longer than " + std::to_string(max_length) + " bytes");
  }
  return s;
}

std::optional<bool> JsonFields::optional_bool(const std::string& key) {
  const nlohmann::json* v = member(key);
  if (v == nullptr) return std::nullopt;
  if (!v->is_boolean()) {
    throw invalid_field(key, std::string("must be a boolean, not ") + v->type_name());
  }
  return v->get<bool>();
}

std::optional<std::int64_t> JsonFields::optional_int(const std::string& key, std::int64_t min,
                                                     std::int64_t max) {
  const nlohmann::json* v = member(key);
  if (v == nullptr) return std::nullopt;
  if (!v->is_number_integer()) {
    throw invalid_field(key, std::string("must be an integer, not ") + v->type_name());
  }
  // An unsigned value past int64's range would wrap when read as signed.
  const bool too_large =
      v->is_number_unsigned() && v->get<std::uint64_t>() > static_cast<std::uint64_t>(max);
  const auto n = too_large ? max : v->get<std::int64_t>();
  if (too_large || n < min || n > max) {
    throw invalid_field(key,
                        "must be between " + std::to_string(min) + " and " + std::to_string(max));
  }
  return n;
}

std::optional<double> JsonFields::optional_number(const std::string& key, double min, double max) {
  const nlohmann::json* v = member(key);
  if (v == nullptr) return std::nullopt;
  if (!v->is_number()) {
    throw invalid_field(key, std::string("must be a number, not ") + v->type_name());
  }
  const double x = v->get<double>();
  if (!(x >= min && x <= max)) {
    throw invalid_field(key,
                        "must be between " + std::to_string(min) + " and " + std::to_string(max));
  }
  return x;
}

const nlohmann::json* JsonFields::optional_member(const std::string& key) { return member(key); }

void JsonFields::reject_unknown() const {
  for (const auto& [key, value] : object_.items()) {
    if (known_.count(key) == 0) throw invalid_field(key, "is not a known field");
  }
}

}  // namespace patrol::api
