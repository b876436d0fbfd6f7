#include "core/registration/matching.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

namespace patrol {

cv::Mat as_float(const cv::Mat& descriptors) {
  assert(descriptors.empty() || descriptors.type() == CV_32F || descriptors.type() == CV_8U);
  if (descriptors.type() == CV_32F) return descriptors;
  cv::Mat f;
  descriptors.convertTo(f, CV_32F);
  return f;
}

std::vector<FeatureMatch> match_features(const cv::Mat& query, const cv::Mat& train,
                                         const MatchParams& params) {
  // The ratio test needs a second nearest neighbour.
  if (query.rows == 0 || train.rows < 2) return {};
  const cv::Mat q32 = as_float(query), t32 = as_float(train);
  std::vector<std::vector<cv::DMatch>> knn;
  if (params.approximate && train.rows >= params.approximate_from_rows) {
    // FLANN draws its tree randomisation from this thread's cv::theRNG(): seeded for the
    // build, restored afterwards.
    const cv::RNG saved = cv::theRNG();
    cv::theRNG() = cv::RNG(params.seed);
    cv::flann::Index index(t32, cv::flann::KDTreeIndexParams(params.kd_trees),
                           cvflann::FLANN_DIST_L2);
    cv::theRNG() = saved;
    cv::Mat indices, dists;
    index.knnSearch(q32, indices, dists, 2, cv::flann::SearchParams(params.checks));
    knn.resize(static_cast<std::size_t>(query.rows));
    for (int q = 0; q < query.rows; ++q) {
      for (int j = 0; j < 2; ++j) {
        const int t = indices.at<int>(q, j);
        if (t < 0 || t >= train.rows) break;
        // FLANN's L2 gives squared distances.
        knn[static_cast<std::size_t>(q)].emplace_back(q, t, std::sqrt(dists.at<float>(q, j)));
      }
    }
  } else {
    cv::BFMatcher matcher(cv::NORM_L2, /*crossCheck=*/false);
    matcher.knnMatch(q32, t32, knn, 2);
  }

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
