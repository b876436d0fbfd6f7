#pragma once

#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace patrol::api {

namespace http = boost::beast::http;
using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

/// Beast (Boost 1.74) has its own string_view; this is the standard one over the same bytes.
inline std::string_view to_std(boost::beast::string_view s) { return {s.data(), s.size()}; }

/// A response with a JSON body (application/json), keep-alive and version of `req`.
Response json_response(const Request& req, http::status status, const nlohmann::json& body);
/// A response with any body and content type.
Response text_response(const Request& req, http::status status, std::string body,
                       const std::string& content_type);

}  // namespace patrol::api
