// GET /, /ui and /ui/{path...}: the dashboard's files from the web root.
#include <boost/beast/http/field.hpp>
#include <fstream>
#include <sstream>

#include "api/routes/common.hpp"
#include "api/routes/routes.hpp"

namespace patrol::api {
namespace {

/// Largest file served, bytes: the dashboard is a few small files.
constexpr std::uintmax_t kMaxFileBytes = 8 << 20;

std::string content_type(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  return "application/octet-stream";
}

/// The file under `root` that `segments` name, or a 404. Segments were decoded and
/// "."/".." refused by parse_target already; here an encoded separator or NUL inside a
/// segment, a hidden file, and a symlink that leaves the root are refused as well.
std::filesystem::path resolve(const std::filesystem::path& root,
                              const std::vector<std::string>& segments) {
  std::filesystem::path p = root;
  for (const auto& s : segments) {
    if (s.empty() || s.front() == '.' || s.find_first_of("/\\") != std::string::npos ||
        s.find('\0') != std::string::npos) {
      throw not_found("the file " + s);
    }
    p /= s;
  }
  std::error_code ec;
  auto real = std::filesystem::canonical(p, ec);
  const auto real_root = std::filesystem::canonical(root, ec);
  if (ec || std::filesystem::is_directory(real)) throw not_found("the file");
  const auto rel = real.lexically_relative(real_root);
  if (rel.empty() || *rel.begin() == "..") throw not_found("the file");
  if (!std::filesystem::is_regular_file(real) || std::filesystem::file_size(real) > kMaxFileBytes) {
    throw not_found("the file");
  }
  return real;
}

}  // namespace

void add_static_routes(Router& router, RouteDeps& deps) {
  if (!deps.web_root) return;
  const std::filesystem::path root = *deps.web_root;
  // "/", "/ui" and "/ui/" (the parser drops empty segments) are the dashboard's addresses
  // as people type them.
  const auto to_index = [](RouteContext& c) {
    Response res{http::status::found, c.request.version()};
    res.set(http::field::location, "/ui/index.html");
    res.keep_alive(c.request.keep_alive());
    res.prepare_payload();
    return res;
  };
  router.add({http::verb::get, "/", std::nullopt, to_index});
  router.add({http::verb::get, "/ui", std::nullopt, to_index});
  router.add({http::verb::get, "/ui/{path...}", std::nullopt, [root](RouteContext& c) {
                const std::vector<std::string> rest(c.target.segments.begin() + 1,
                                                    c.target.segments.end());
                const auto file = resolve(root, rest);
                std::ifstream in(file, std::ios::binary);
                std::ostringstream body;
                body << in.rdbuf();
                Response res =
                    text_response(c.request, http::status::ok, body.str(), content_type(file));
                res.set(http::field::cache_control, "no-cache");
                res.set("Content-Security-Policy", "default-src 'self'; connect-src 'self'");
                return res;
              }});
}

}  // namespace patrol::api
