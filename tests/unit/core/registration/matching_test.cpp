#include "core/registration/matching.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <random>

namespace patrol {
namespace {

cv::Mat rows(std::initializer_list<std::initializer_list<float>> r) {
  cv::Mat m(static_cast<int>(r.size()), static_cast<int>(r.begin()->size()), CV_32F);
  int i = 0;
  for (const auto& row : r) {
    int j = 0;
    for (const float v : row) m.at<float>(i, j++) = v;
    ++i;
  }
  return m;
}

TEST(Matching, RatioTestKeepsOnlyDistinctiveMatches) {
  // Query 0 is at distance 1 from train 0 and 10 from train 1: ratio 0.1, a match.
  // Query 1 is equidistant (50.2) from all three (ratio 1 > 0.6): no match.
  // Query 2 is at 5.9 from train 1 and 15.9 from train 0: ratio 0.37, a match.
  const cv::Mat train = rows({{0, 0}, {10, 0}, {0, 100}});
  const cv::Mat query = rows({{1, 0}, {5, 50}, {15.9F, 0}});
  const auto m = match_features(query, train);
  ASSERT_EQ(m.size(), 2U);
  EXPECT_EQ(m[0].query, 0);
  EXPECT_EQ(m[0].train, 0);
  EXPECT_FLOAT_EQ(m[0].distance, 1.0F);
  EXPECT_EQ(m[1].query, 2);
  EXPECT_EQ(m[1].train, 1);
  // Below both ratios (0.1 and 0.37) nothing passes.
  MatchParams strict;
  strict.ratio = 0.09;
  EXPECT_TRUE(match_features(query, train, strict).empty());
}

TEST(Matching, OneToOneKeepsTheBestCandidate) {
  // Queries 0 and 1 both pick train 0 as a distinctive nearest neighbour; only the
  // nearer (query 1, distance 0.5) keeps it.
  const cv::Mat train = rows({{0, 0}, {100, 0}, {0, 100}});
  const cv::Mat query = rows({{2, 0}, {0.5F, 0}, {100, 1}});
  const auto m = match_features(query, train);
  ASSERT_EQ(m.size(), 2U);
  EXPECT_EQ(m[0].query, 1);
  EXPECT_EQ(m[0].train, 0);
  EXPECT_EQ(m[1].query, 2);
  EXPECT_EQ(m[1].train, 1);
}

TEST(Matching, ApproximateNeighboursFindNearlyAllExactMatches) {
  // 3000 SIFT-like train descriptors; 1500 queries: 1000 noisy copies of train rows (noise
  // 10% of the norm, so the ratio test passes) and 500 unrelated rows.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  std::normal_distribution<float> g(0.0F, 1.0F);
  const auto random_rows = [&](int n) {
    cv::Mat d(n, 128, CV_32F);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < 128; ++j) d.at<float>(i, j) = u(rng);
      cv::normalize(d.row(i), d.row(i), 512.0);
    }
    return d;
  };
  const cv::Mat train = random_rows(3000);
  cv::Mat query;
  for (int i = 0; i < 1000; ++i) {
    cv::Mat row = train.row(3 * i).clone();
    for (int j = 0; j < 128; ++j) row.at<float>(0, j) += 0.1F * 512.0F / std::sqrt(128.0F) * g(rng);
    query.push_back(row);
  }
  query.push_back(random_rows(500));
  MatchParams exact;
  exact.approximate = false;
  const auto e = match_features(query, train, exact);
  const auto a = match_features(query, train);  // default: kd-trees above 256 train rows
  std::size_t right = 0;
  for (const auto& m : a) right += m.query < 1000 && m.train == 3 * m.query;
  std::printf("exact %zu matches, approximate %zu, of them right %zu\n", e.size(), a.size(), right);
  EXPECT_GT(e.size(), 950U);  // nearly every copy passes the 0.6 ratio
  // The trees miss few (they visit 64 leaves): at least 90% of the exact matches, and
  // every approximate match is a right one (none of the 500 unrelated rows passes).
  EXPECT_GE(right, e.size() * 9 / 10);
  EXPECT_EQ(right, a.size());
  EXPECT_EQ(match_features(query, train).size(), a.size());  // deterministic
}

TEST(Matching, SimilarityIsEquationOne) {
  EXPECT_DOUBLE_EQ(similarity(30, 100, 200), 30.0 / 150.0);
  EXPECT_DOUBLE_EQ(similarity(0, 0, 0), 0.0);
  const cv::Mat one = rows({{1, 2}});
  EXPECT_TRUE(match_features(one, one).empty());  // a single train row has no ratio test
}

}  // namespace
}  // namespace patrol
