#include "core/detection/evaluation.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <numeric>

namespace patrol {

std::string_view to_string(TruthRole role) {
  switch (role) {
    case TruthRole::kOldPlace:
      return "old_place";
    case TruthRole::kNewPlace:
      return "new_place";
    case TruthRole::kAppearance:
      return "appearance";
  }
  return "unknown";
}

bool kind_fits(RegionKind kind, TruthRole role) {
  switch (role) {
    case TruthRole::kOldPlace:
      return kind == RegionKind::kDisappeared || kind == RegionKind::kColour;
    case TruthRole::kNewPlace:
      return kind == RegionKind::kAppeared || kind == RegionKind::kColour;
    case TruthRole::kAppearance:
      return kind == RegionKind::kColour;
  }
  return false;
}

namespace {

double share_inside(const ChangeRegion& region, const OrientedBox& box, float margin) {
  if (region.points.empty()) return box.contains(region.centroid, margin) ? 1.0 : 0.0;
  const auto inside =
      std::count_if(region.points.begin(), region.points.end(),
                    [&](const Eigen::Vector3f& p) { return box.contains(p, margin); });
  return static_cast<double>(inside) / static_cast<double>(region.points.size());
}

}  // namespace

MatchResult match_regions(std::span<const ChangeRegion> regions, std::span<const TruthChange> truth,
                          const TruthMatchParams& params) {
  MatchResult out;
  out.reported.resize(regions.size());
  out.truth.resize(truth.size());
  for (std::size_t c = 0; c < truth.size(); ++c)
    out.truth[c].regions.resize(truth[c].regions.size());
  const auto margin = static_cast<float>(params.margin_m);

  for (std::size_t i = 0; i < regions.size(); ++i) {
    const ChangeRegion& r = regions[i];
    ReportedMatch& m = out.reported[i];
    m.transient = r.transient;
    ++out.summary.reported;
    if (r.transient) {
      ++out.summary.transient;
      continue;
    }
    ++out.summary.alarms;
    for (std::size_t c = 0; c < truth.size(); ++c) {
      for (std::size_t g = 0; g < truth[c].regions.size(); ++g) {
        const TruthRegion& t = truth[c].regions[g];
        const double share = share_inside(r, t.box, margin);
        if (share < params.min_share) continue;
        const bool fits = kind_fits(r.kind, t.role);
        TruthRegionMatch& tm = out.truth[c].regions[g];
        (fits ? tm.fitting : tm.other).push_back(i);
        if (r.kind != RegionKind::kColour) out.truth[c].range_region = true;
        // The best match: a fitting one before any other, then the largest share.
        const bool better =
            m.change < 0 || (fits && !m.fitting) || (fits == m.fitting && share > m.share);
        if (better) {
          m.change = static_cast<int>(c);
          m.region = static_cast<int>(g);
          m.share = share;
          m.fitting = fits;
        }
      }
    }
    m.false_alarm = m.change < 0;
    out.summary.false_alarms += m.false_alarm ? 1U : 0U;
  }

  out.summary.changes_total = truth.size();
  for (TruthChangeMatch& tc : out.truth) {
    out.summary.regions_total += tc.regions.size();
    for (const TruthRegionMatch& tr : tc.regions) {
      out.summary.regions_detected += tr.detected() ? 1U : 0U;
      tc.detected = tc.detected || tr.detected();
    }
    out.summary.changes_detected += tc.detected ? 1U : 0U;
  }
  return out;
}

RankingScores rank_scores(std::span<const float> scores, std::span<const std::uint8_t> positive) {
  assert(scores.size() == positive.size());
  std::vector<std::size_t> order;
  order.reserve(scores.size());
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (std::isfinite(scores[i])) order.push_back(i);
  }
  // Descending score: thresholds from the highest.
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return scores[a] > scores[b]; });
  RankingScores out;
  for (const std::size_t i : order) (positive[i] != 0 ? out.positives : out.negatives) += 1;
  if (out.positives == 0) return out;

  // One pass over groups of tied scores. AUROC: each positive counts the negatives ranked
  // strictly below it plus half of its tied ones. AP: precision at each group's end times
  // the recall it adds.
  const auto P = static_cast<double>(out.positives);
  double negatives_above = 0.0, positives_above = 0.0;
  double u = 0.0, ap = 0.0;
  for (std::size_t start = 0; start < order.size();) {
    std::size_t end = start;
    double pos = 0.0, neg = 0.0;
    while (end < order.size() && scores[order[end]] == scores[order[start]]) {
      (positive[order[end]] != 0 ? pos : neg) += 1.0;
      ++end;
    }
    const auto N = static_cast<double>(out.negatives);
    u += pos * ((N - negatives_above - neg) + 0.5 * neg);
    positives_above += pos;
    negatives_above += neg;
    if (pos > 0.0) ap += (pos / P) * (positives_above / (positives_above + negatives_above));
    start = end;
  }
  out.average_precision = ap;
  if (out.negatives > 0) out.auroc = u / (P * static_cast<double>(out.negatives));
  return out;
}

ErrorSummary summarise_errors(std::vector<double> values) {
  ErrorSummary out;
  out.count = values.size();
  if (values.empty()) return out;
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  out.median =
      values.size() % 2 == 1 ? *mid : 0.5 * (*mid + *std::max_element(values.begin(), mid));
  out.max = *std::max_element(values.begin(), values.end());
  return out;
}

}  // namespace patrol
