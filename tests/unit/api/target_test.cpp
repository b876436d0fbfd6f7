#include "api/target.hpp"

#include <gtest/gtest.h>

#include "api/problem.hpp"

namespace patrol::api {
namespace {

TEST(Target, DecodesSegmentsAndQuery) {
  const Target t = parse_target("/api/v1/alarms/12?state=open&note=a+b%21&flag");
  EXPECT_EQ(t.path, "/api/v1/alarms/12");
  EXPECT_EQ(t.segments, (std::vector<std::string>{"api", "v1", "alarms", "12"}));
  EXPECT_EQ(t.query.at("state"), "open");
  EXPECT_EQ(t.query.at("note"), "a b!");
  EXPECT_EQ(t.query.at("flag"), "");
}

TEST(Target, EncodedSlashStaysInsideItsSegment) {
  const Target t = parse_target("/ui/a%2Fb");
  EXPECT_EQ(t.segments, (std::vector<std::string>{"ui", "a/b"}));
}

TEST(Target, RefusesWhatCouldClimbOrConfuse) {
  for (const char* bad : {"", "relative", "/a/../b", "/a/%2e%2E/b", "/a/./b", "/a%", "/a%4",
                          "/a%g0", "/a%00b", "/a?x=%0a", "/a?x=1&x=2", "http://host/a"}) {
    EXPECT_THROW(parse_target(bad), ApiError) << bad;
  }
}

TEST(Target, PageLimitsAreChecked) {
  Limits limits;
  EXPECT_EQ(page_request(parse_target("/x"), limits).limit, limits.default_page_size);
  EXPECT_FALSE(page_request(parse_target("/x"), limits).cursor.has_value());
  EXPECT_EQ(page_request(parse_target("/x?limit=7&cursor=99"), limits).cursor, 99);
  EXPECT_THROW(page_request(parse_target("/x?limit=501"), limits), ApiError);
  EXPECT_THROW(page_request(parse_target("/x?cursor=0"), limits), ApiError);
  EXPECT_THROW(page_request(parse_target("/x?limit=1e3"), limits), ApiError);
  EXPECT_THROW(page_request(parse_target("/x?limit=99999999999999999999"), limits), ApiError);
}

}  // namespace
}  // namespace patrol::api
