#include "core/registration/matching.hpp"

#include <algorithm>
#include <cassert>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

namespace patrol {

std::vector<FeatureMatch> match_features(const cv::Mat& query, const cv::Mat& train,
                                         const MatchParams& params) {
  assert(query.empty() || query.type() == CV_32F);
  assert(train.empty() || train.type() == CV_32F);
  // The ratio test needs a second nearest neighbour.
  if (query.rows == 0 || train.rows < 2) return {};
  cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(query, train, knn, 2);

  // best[t]: the candidate with the smallest distance claiming train row t (one-to-one).
  std::vector<FeatureMatch> best(static_cast<std::size_t>(train.rows));
  for (const auto& k : knn) {
    if (k.size() < 2) continue;
    if (!(double{k[0].distance} < params.ratio * double{k[1].distance})) continue;
    FeatureMatch& slot = best[static_cast<std::size_t>(k[0].trainIdx)];
    if (slot.query < 0 || k[0].distance < slot.distance ||
        (k[0].distance == slot.distance && k[0].queryIdx < slot.query)) {
      slot = {k[0].queryIdx, k[0].trainIdx, k[0].distance};
    }
  }
  std::vector<FeatureMatch> out;
  for (const auto& m : best) {
    if (m.query >= 0) out.push_back(m);
  }
  std::sort(out.begin(), out.end(),
            [](const FeatureMatch& a, const FeatureMatch& b) { return a.query < b.query; });
  return out;
}

double similarity(std::size_t matches, std::size_t n_a, std::size_t n_b) {
  if (n_a + n_b == 0) return 0.0;
  return static_cast<double>(matches) / (0.5 * static_cast<double>(n_a + n_b));
}

}  // namespace patrol
