#include "api/metrics.hpp"

#include <gtest/gtest.h>

namespace patrol::api {
namespace {

TEST(Metrics, RendersPrometheusTextFormat) {
  Metrics m;
  m.describe("patrol_things_total", Metrics::Type::kCounter, "Things counted");
  m.describe("patrol_wait_seconds", Metrics::Type::kHistogram, "Waits", {0.1, 1.0});
  m.increment("patrol_things_total", {{"kind", "a\"b"}}, 2);
  m.observe("patrol_wait_seconds", {}, 0.05);
  m.observe("patrol_wait_seconds", {}, 0.5);
  m.observe("patrol_wait_seconds", {}, 5.0);
  const std::string text = m.render();
  EXPECT_NE(text.find("# TYPE patrol_things_total counter\n"), std::string::npos);
  EXPECT_NE(text.find("patrol_things_total{kind=\"a\\\"b\"} 2\n"), std::string::npos) << text;
  // Buckets are cumulative; +Inf equals the count.
  EXPECT_NE(text.find("patrol_wait_seconds_bucket{le=\"0.1\"} 1\n"), std::string::npos) << text;
  EXPECT_NE(text.find("patrol_wait_seconds_bucket{le=\"1\"} 2\n"), std::string::npos);
  EXPECT_NE(text.find("patrol_wait_seconds_bucket{le=\"+Inf\"} 3\n"), std::string::npos);
  EXPECT_NE(text.find("patrol_wait_seconds_count 3\n"), std::string::npos);
  EXPECT_NE(text.find("patrol_wait_seconds_sum 5.55\n"), std::string::npos) << text;
}

TEST(Metrics, CollectorsRunAtRender) {
  Metrics m;
  m.describe("patrol_depth", Metrics::Type::kGauge, "Depth");
  int calls = 0;
  m.add_collector([&calls](Metrics& self) { self.set("patrol_depth", {}, ++calls); });
  EXPECT_NE(m.render().find("patrol_depth 1\n"), std::string::npos);
  EXPECT_NE(m.render().find("patrol_depth 2\n"), std::string::npos);
}

}  // namespace
}  // namespace patrol::api
