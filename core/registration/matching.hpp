#pragma once

#include <opencv2/core/mat.hpp>
#include <vector>

namespace patrol {

struct MatchParams {
  /// Sec. III-A: a match needs nearest distance < ratio x second nearest distance.
  double ratio = 0.6;
};

/// A pair of matched features: row `query` of the first set, row `train` of the second.
struct FeatureMatch {
  int query = -1;
  int train = -1;
  float distance = 0.0F;  ///< Euclidean descriptor distance
};

/// Sec. III-A matching of descriptor sets `query` and `train` (CV_32F rows): for each query
/// row, its nearest train row is a potential match if nearer than `ratio` x the second
/// nearest; no train row is matched twice, the nearest of its candidates is kept. Exact
/// (brute force), deterministic; sorted by query row.
std::vector<FeatureMatch> match_features(const cv::Mat& query, const cv::Mat& train,
                                         const MatchParams& params = {});

/// Eq. 1: S = M / (0.5 (nFa + nFb)), 0 when both sets are empty.
double similarity(std::size_t matches, std::size_t n_a, std::size_t n_b);

}  // namespace patrol
