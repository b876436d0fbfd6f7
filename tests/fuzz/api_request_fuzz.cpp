// libFuzzer target for what the API does with a client's bytes before any route runs:
// Beast's request parser under the API's limits, then the target decoder (paths,
// percent-escapes, query) and the JSON body reader with its depth limit. Every input
// must end in a request or an ApiError (a 4xx problem), never a crash or a hang.
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http/parser.hpp>
#include <cstddef>
#include <cstdint>

#include "api/json_input.hpp"
#include "api/limits.hpp"
#include "api/problem.hpp"
#include "api/target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace http = boost::beast::http;
  const patrol::api::Limits limits;
  http::request_parser<http::string_body> parser;
  parser.header_limit(static_cast<std::uint32_t>(limits.max_header_bytes));
  parser.body_limit(limits.max_body_bytes);
  parser.eager(true);
  boost::beast::error_code ec;
  parser.put(boost::asio::buffer(data, size), ec);
  if (ec || !parser.is_done()) return 0;
  const patrol::api::Request& req = parser.get();
  try {
    const auto target = patrol::api::parse_target(patrol::api::to_std(req.target()));
    (void)patrol::api::page_request(target, limits);
    if (!req.body().empty()) {
      const auto body = patrol::api::parse_json_object(req, limits.max_json_depth);
      patrol::api::JsonFields fields(body);
      (void)fields.optional_string("note", 2000);
      (void)fields.optional_int("n", 0, 100);
      fields.reject_unknown();
    }
  } catch (const patrol::api::ApiError& e) {
    const auto res = patrol::api::problem_response(req, e);
    if (res.result_int() < 400 || res.result_int() >= 500) __builtin_trap();
  }
  return 0;
}
