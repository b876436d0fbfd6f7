#include "core/registration/matching.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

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

TEST(Matching, SimilarityIsEquationOne) {
  EXPECT_DOUBLE_EQ(similarity(30, 100, 200), 30.0 / 150.0);
  EXPECT_DOUBLE_EQ(similarity(0, 0, 0), 0.0);
  const cv::Mat one = rows({{1, 2}});
  EXPECT_TRUE(match_features(one, one).empty());  // a single train row has no ratio test
}

}  // namespace
}  // namespace patrol
