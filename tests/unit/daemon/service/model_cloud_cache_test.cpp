#include "daemon/service/model_cloud_cache.hpp"

#include <gtest/gtest.h>

namespace patrol::daemon {
namespace {

std::shared_ptr<const std::string> ply(std::size_t bytes, char fill = 'p') {
  return std::make_shared<const std::string>(bytes, fill);
}

TEST(ModelCloudCache, TheSecondRequestIsServedFromTheCache) {
  ModelCloudCache cache;
  const ModelCloudKey key{7, 1, 0.04, 300000};
  EXPECT_EQ(cache.find(key), nullptr);
  const auto made = ply(1000);
  cache.insert(key, made);
  EXPECT_EQ(cache.find(key), made);  // the same bytes, not made again
  const auto s = cache.stats();
  EXPECT_EQ(s.hits, 1U);
  EXPECT_EQ(s.misses, 1U);
  EXPECT_EQ(s.entries, 1U);
  EXPECT_EQ(s.bytes, 1000U);
}

TEST(ModelCloudCache, EveryPartOfTheKeyTellsCloudsApart) {
  ModelCloudCache cache;
  cache.insert({7, 1, 0.04, 300000}, ply(10));
  EXPECT_EQ(cache.find({8, 1, 0.04, 300000}), nullptr);  // another model
  EXPECT_EQ(cache.find({7, 2, 0.04, 300000}), nullptr);  // the same model rebuilt, loaded again
  EXPECT_EQ(cache.find({7, 1, 0.05, 300000}), nullptr);  // another voxel size
  EXPECT_EQ(cache.find({7, 1, 0.0, 300000}), nullptr);   // not filtered
  EXPECT_EQ(cache.find({7, 1, 0.04, 1000}), nullptr);    // another cap
  EXPECT_NE(cache.find({7, 1, 0.04, 300000}), nullptr);
  EXPECT_EQ(cache.stats().misses, 5U);
}

TEST(ModelCloudCache, InvalidateDropsOnlyThatModelsClouds) {
  ModelCloudCache cache;
  cache.insert({7, 1, 0.04, 0}, ply(10));
  cache.insert({7, 1, 0.1, 0}, ply(20));
  cache.insert({9, 3, 0.04, 0}, ply(40));
  cache.invalidate(7);
  EXPECT_EQ(cache.find({7, 1, 0.04, 0}), nullptr);
  EXPECT_EQ(cache.find({7, 1, 0.1, 0}), nullptr);
  EXPECT_NE(cache.find({9, 3, 0.04, 0}), nullptr);
  EXPECT_EQ(cache.stats().entries, 1U);
  EXPECT_EQ(cache.stats().bytes, 40U);
}

TEST(ModelCloudCache, TheLeastRecentlyUsedGoFirstToStayWithinBytes) {
  ModelCloudCache cache({.max_bytes = 100, .max_entries = 10});
  cache.insert({1, 1, 0.04, 0}, ply(40));
  cache.insert({2, 1, 0.04, 0}, ply(40));
  ASSERT_NE(cache.find({1, 1, 0.04, 0}), nullptr);  // 1 is now used more recently than 2
  cache.insert({3, 1, 0.04, 0}, ply(40));           // 120 bytes > 100: one must go
  EXPECT_EQ(cache.find({2, 1, 0.04, 0}), nullptr);
  EXPECT_NE(cache.find({1, 1, 0.04, 0}), nullptr);
  EXPECT_NE(cache.find({3, 1, 0.04, 0}), nullptr);
  EXPECT_EQ(cache.stats().bytes, 80U);
}

TEST(ModelCloudCache, StaysWithinItsEntriesAndKeepsNoCloudLargerThanItAll) {
  ModelCloudCache cache({.max_bytes = 100, .max_entries = 2});
  cache.insert({1, 1, 0.04, 0}, ply(1));
  cache.insert({2, 1, 0.04, 0}, ply(1));
  cache.insert({3, 1, 0.04, 0}, ply(1));
  EXPECT_EQ(cache.stats().entries, 2U);
  EXPECT_EQ(cache.find({1, 1, 0.04, 0}), nullptr);
  cache.insert({4, 1, 0.04, 0}, ply(101));
  EXPECT_EQ(cache.find({4, 1, 0.04, 0}), nullptr);
  EXPECT_EQ(cache.stats().entries, 2U);
}

TEST(ModelCloudCache, InsertingAgainReplacesTheCloud) {
  ModelCloudCache cache;
  cache.insert({1, 1, 0.04, 0}, ply(10, 'a'));
  const auto again = ply(30, 'b');
  cache.insert({1, 1, 0.04, 0}, again);
  EXPECT_EQ(cache.find({1, 1, 0.04, 0}), again);
  EXPECT_EQ(cache.stats().entries, 1U);
  EXPECT_EQ(cache.stats().bytes, 30U);
}

}  // namespace
}  // namespace patrol::daemon
