// Scoring detections against ground truth (core/detection/evaluation.hpp): region
// matching by kind and overlap, false alarms, and the ranking metrics of the point scores.

#include "core/detection/evaluation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace patrol {
namespace {

OrientedBox box_at(float x, float y, float half) {
  OrientedBox b;
  b.centre = {x, y, half};
  b.half_extents = Eigen::Vector3f::Constant(half);
  return b;
}

// A region of `kind` with `n` member points spread on a line from (x0, y) to (x1, y).
ChangeRegion region(RegionKind kind, float x0, float x1, float y, int n = 20) {
  ChangeRegion r;
  r.kind = kind;
  for (int i = 0; i < n; ++i) {
    const float t = static_cast<float>(i) / static_cast<float>(n - 1);
    r.points.emplace_back(x0 + t * (x1 - x0), y, 0.2F);
  }
  r.centroid = {0.5F * (x0 + x1), y, 0.2F};
  r.point_count = r.points.size();
  return r;
}

// A moved chair (old place at x = 1, new place at x = 3) and a colour-only change at x = 6.
std::vector<TruthChange> truth() {
  TruthChange moved{"B", "chair moved", {}};
  moved.regions.push_back({TruthRole::kOldPlace, box_at(1.0F, 0.0F, 0.3F), true});
  moved.regions.push_back({TruthRole::kNewPlace, box_at(3.0F, 0.0F, 0.3F), true});
  TruthChange colour{"b", "stripe", {}};
  colour.regions.push_back({TruthRole::kAppearance, box_at(6.0F, 0.0F, 0.2F), false});
  return {moved, colour};
}

TEST(Evaluation, KindsFitTheirRoles) {
  EXPECT_TRUE(kind_fits(RegionKind::kAppeared, TruthRole::kNewPlace));
  EXPECT_FALSE(kind_fits(RegionKind::kAppeared, TruthRole::kOldPlace));
  EXPECT_FALSE(kind_fits(RegionKind::kAppeared, TruthRole::kAppearance));
  EXPECT_TRUE(kind_fits(RegionKind::kDisappeared, TruthRole::kOldPlace));
  EXPECT_FALSE(kind_fits(RegionKind::kDisappeared, TruthRole::kNewPlace));
  EXPECT_TRUE(kind_fits(RegionKind::kColour, TruthRole::kAppearance));
  EXPECT_TRUE(kind_fits(RegionKind::kColour, TruthRole::kNewPlace));
}

TEST(Evaluation, MatchesRegionsToChangesByKindAndOverlap) {
  std::vector<ChangeRegion> regions;
  regions.push_back(region(RegionKind::kAppeared, 2.8F, 3.2F, 0.0F));     // 0: B new place
  regions.push_back(region(RegionKind::kAppeared, 0.8F, 1.2F, 0.0F));     // 1: wrong kind at B old
  regions.push_back(region(RegionKind::kColour, 5.9F, 6.1F, 0.05F));      // 2: b
  regions.push_back(region(RegionKind::kAppeared, 8.0F, 8.5F, 0.0F));     // 3: nothing there
  regions.push_back(region(RegionKind::kDisappeared, 9.0F, 9.4F, 0.0F));  // 4: transient
  regions.back().transient = true;
  // 5: reaches into B's new place with 3 of 20 points (15%, below min_share 25%).
  regions.push_back(region(RegionKind::kAppeared, 3.3F, 5.2F, 0.0F));

  const MatchResult m = match_regions(regions, truth());
  ASSERT_EQ(m.reported.size(), 6U);
  EXPECT_EQ(m.reported[0].change, 0);
  EXPECT_EQ(m.reported[0].region, 1);
  EXPECT_TRUE(m.reported[0].fitting);
  EXPECT_DOUBLE_EQ(m.reported[0].share, 1.0);
  EXPECT_EQ(m.reported[1].change, 0);   // overlaps the old place: not a false alarm ...
  EXPECT_FALSE(m.reported[1].fitting);  // ... but does not detect it
  EXPECT_FALSE(m.reported[1].false_alarm);
  EXPECT_EQ(m.reported[2].change, 1);
  EXPECT_TRUE(m.reported[3].false_alarm);
  EXPECT_TRUE(m.reported[4].transient);
  EXPECT_FALSE(m.reported[4].false_alarm);
  EXPECT_TRUE(m.reported[5].false_alarm);

  ASSERT_EQ(m.truth.size(), 2U);
  EXPECT_FALSE(m.truth[0].regions[0].detected());  // old place: only the wrong kind
  EXPECT_EQ(m.truth[0].regions[0].other, std::vector<std::size_t>{1});
  EXPECT_EQ(m.truth[0].regions[1].fitting, std::vector<std::size_t>{0});
  EXPECT_TRUE(m.truth[0].detected);
  EXPECT_TRUE(m.truth[0].range_region);
  EXPECT_TRUE(m.truth[1].detected);
  EXPECT_FALSE(m.truth[1].range_region);  // colour only, as it should be

  EXPECT_EQ(m.summary.changes_total, 2U);
  EXPECT_EQ(m.summary.changes_detected, 2U);
  EXPECT_EQ(m.summary.regions_total, 3U);
  EXPECT_EQ(m.summary.regions_detected, 2U);
  EXPECT_EQ(m.summary.reported, 6U);
  EXPECT_EQ(m.summary.alarms, 5U);
  EXPECT_EQ(m.summary.transient, 1U);
  EXPECT_EQ(m.summary.false_alarms, 2U);
}

TEST(Evaluation, MarginDecidesOverlapNearTheBox) {
  // Box of B's new place spans x 2.7..3.3; the region lies 5..15 cm beyond it.
  const std::vector<ChangeRegion> regions{region(RegionKind::kAppeared, 3.35F, 3.45F, 0.0F)};
  TruthMatchParams p;
  p.margin_m = 0.1;  // covers half the points: 50% >= 25%
  EXPECT_TRUE(match_regions(regions, truth(), p).truth[0].regions[1].detected());
  p.margin_m = 0.0;
  EXPECT_FALSE(match_regions(regions, truth(), p).truth[0].regions[1].detected());
}

TEST(Evaluation, RankingOfSeparatedScoresIsPerfect) {
  const std::vector<float> s{0.9F, 0.8F, 0.1F, 0.2F, 0.0F};
  const std::vector<std::uint8_t> pos{1, 1, 0, 0, 0};
  const RankingScores r = rank_scores(s, pos);
  EXPECT_EQ(r.positives, 2U);
  EXPECT_EQ(r.negatives, 3U);
  EXPECT_DOUBLE_EQ(*r.auroc, 1.0);
  EXPECT_DOUBLE_EQ(*r.average_precision, 1.0);
}

TEST(Evaluation, RankingCountsTiesHalfAndSkipsNonFinite) {
  // Ranked: 0.9 (+), 0.5 (-), 0.5 (+), 0.1 (-); NaN skipped.
  // AUROC: the + at 0.9 beats both negatives (2), the + at 0.5 beats the 0.1 and ties the
  // 0.5 (1.5): 3.5 / (2 x 2) = 0.875.
  // AP: threshold 0.9: precision 1, recall +1/2; threshold 0.5 (the tie is one threshold):
  // precision 2/3, recall +1/2: 0.5 + 1/3.
  const std::vector<float> s{0.9F, 0.5F, 0.5F, 0.1F, std::numeric_limits<float>::quiet_NaN()};
  const std::vector<std::uint8_t> pos{1, 0, 1, 0, 1};
  const RankingScores r = rank_scores(s, pos);
  EXPECT_EQ(r.positives, 2U);
  EXPECT_EQ(r.negatives, 2U);
  EXPECT_NEAR(*r.auroc, 0.875, 1e-12);
  EXPECT_NEAR(*r.average_precision, 0.5 + 1.0 / 3.0, 1e-12);
}

TEST(Evaluation, RankingWithoutBothClassesHasNoAuroc) {
  const std::vector<float> s{0.3F, 0.4F};
  const std::vector<std::uint8_t> none{0, 0};
  EXPECT_FALSE(rank_scores(s, none).auroc.has_value());
  EXPECT_FALSE(rank_scores(s, none).average_precision.has_value());
  const std::vector<std::uint8_t> all{1, 1};
  EXPECT_FALSE(rank_scores(s, all).auroc.has_value());
  EXPECT_DOUBLE_EQ(*rank_scores(s, all).average_precision, 1.0);
}

TEST(Evaluation, ErrorSummaryMedianAndWorst) {
  const ErrorSummary odd = summarise_errors({0.03, 0.01, 0.02});
  EXPECT_EQ(odd.count, 3U);
  EXPECT_DOUBLE_EQ(*odd.median, 0.02);
  EXPECT_DOUBLE_EQ(*odd.max, 0.03);
  const ErrorSummary even = summarise_errors({0.04, 0.01, 0.03, 0.02});
  EXPECT_DOUBLE_EQ(*even.median, 0.025);
  EXPECT_DOUBLE_EQ(*even.max, 0.04);
  EXPECT_FALSE(summarise_errors({}).median.has_value());
}

}  // namespace
}  // namespace patrol
