#pragma once

#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <vector>

namespace patrol {

struct MatchParams {
  /// Sec. III-A: a match needs nearest distance < ratio x second nearest distance.
  double ratio = 0.6;
  /// The two nearest train rows of each query row from randomised kd-trees (FLANN) instead
  /// of brute force once the train set has at least `approximate_from_rows` rows: brute
  /// force costs n_query x n_train x 128 (several seconds for two scans of 7000
  /// keypoints), the trees a few tens of milliseconds. An approximate neighbour can miss a
  /// match or let a less distinctive one pass the ratio test; the rules stay the paper's.
  bool approximate = true;
  int approximate_from_rows = 256;
  int kd_trees = 4;        ///< randomised kd-trees
  int checks = 32;         ///< leaves visited per query row
  std::uint32_t seed = 1;  ///< seeds the trees' randomisation: results are deterministic
  friend bool operator==(const MatchParams&, const MatchParams&) = default;
};

/// A pair of matched features: row `query` of the first set, row `train` of the second.
struct FeatureMatch {
  int query = -1;
  int train = -1;
  float distance = 0.0F;  ///< Euclidean descriptor distance
};

/// `descriptors` (CV_8U or CV_32F rows) as CV_32F; shared, not copied, when already so.
cv::Mat as_float(const cv::Mat& descriptors);

/// Sec. III-A matching of descriptor sets `query` and `train` (CV_8U or CV_32F rows): for each
/// query row, its nearest train row is a potential match if nearer than `ratio` x the second
/// nearest; no train row is matched twice, the nearest of its candidates is kept.
/// Deterministic (brute force, or seeded kd-trees, see MatchParams); sorted by query row.
std::vector<FeatureMatch> match_features(const cv::Mat& query, const cv::Mat& train,
                                         const MatchParams& params = {});

/// Eq. 1: S = M / (0.5 (nFa + nFb)), 0 when both sets are empty.
double similarity(std::size_t matches, std::size_t n_a, std::size_t n_b);

}  // namespace patrol
