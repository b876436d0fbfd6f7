// The dashboard's routes (api/routes/static_files.cpp): its addresses, its files, and
// what is refused under the web root.
#include <gtest/gtest.h>

#include <fstream>

#include "api_fixture.hpp"

namespace patrol::api {
namespace {

using patrol::testing::ApiFixture;

constexpr const char* kIndex = "<!doctype html><title>patrold</title>";
constexpr const char* kScript = "export const x = 1;\n";

// A router over a web root holding index.html and js/app.js.
struct WebFixture {
  WebFixture() {
    std::filesystem::create_directories(root / "js");
    std::ofstream(root / "index.html") << kIndex;
    std::ofstream(root / "js" / "app.js") << kScript;
    RouteDeps deps = f.deps;
    deps.web_root = root;
    add_all_routes(router, deps);
  }
  Response get(const std::string& target, http::verb method = http::verb::get) {
    Request req{method, target, 11};
    req.prepare_payload();
    return router.handle(req);
  }

  ApiFixture f{true};
  std::filesystem::path root = f.dir / "web";
  Metrics metrics;
  Router router{f.auth, f.tickets, metrics, {}};
};

TEST(StaticFiles, EveryAddressOfTheDashboardLeadsToItsIndex) {
  WebFixture w;
  for (const char* target : {"/", "/ui", "/ui/"}) {
    const auto res = w.get(target);
    EXPECT_EQ(res.result(), http::status::found) << target;
    EXPECT_EQ(res[http::field::location], "/ui/index.html") << target;
  }
}

TEST(StaticFiles, FilesComeWithTheirTypes) {
  WebFixture w;
  const auto index = w.get("/ui/index.html");
  EXPECT_EQ(index.result(), http::status::ok);
  EXPECT_EQ(index.body(), kIndex);
  EXPECT_EQ(index[http::field::content_type], "text/html; charset=utf-8");
  const auto script = w.get("/ui/js/app.js");
  EXPECT_EQ(script.result(), http::status::ok);
  EXPECT_EQ(script.body(), kScript);
  EXPECT_EQ(script[http::field::content_type], "text/javascript; charset=utf-8");
}

TEST(StaticFiles, HeadGivesTheFilesLengthWithoutItsBody) {
  WebFixture w;
  const auto res = w.get("/ui/index.html", http::verb::head);
  EXPECT_EQ(res.result(), http::status::ok);
  EXPECT_TRUE(res.body().empty());
  EXPECT_EQ(res[http::field::content_length], std::to_string(std::string(kIndex).size()));
  EXPECT_EQ(res[http::field::content_type], "text/html; charset=utf-8");
}

TEST(StaticFiles, MissingFilesDirectoriesAndHiddenFilesAre404) {
  WebFixture w;
  std::ofstream(w.root / ".secret") << "x";
  for (const char* target : {"/ui/missing.html", "/ui/js", "/ui/js/", "/ui/.secret"}) {
    const auto res = w.get(target);
    EXPECT_EQ(res.result(), http::status::not_found) << target;
    EXPECT_EQ(res[http::field::content_type], "application/problem+json") << target;
  }
}

}  // namespace
}  // namespace patrol::api
