#include "core/registration/similarity_index.hpp"

#include <algorithm>
#include <cassert>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

namespace patrol {

SimilarityIndex::SimilarityIndex(std::span<const cv::Mat> descriptors, SimilarityIndexParams params)
    : params_(params) {
  std::vector<cv::Mat> blocks;
  int row = 0;
  for (std::size_t s = 0; s < descriptors.size(); ++s) {
    const cv::Mat& d = descriptors[s];
    assert(d.empty() || d.type() == CV_32F);
    offsets_.push_back(row);
    counts_.push_back(d.rows);
    row += d.rows;
    if (d.rows > 0) blocks.push_back(d);
    owner_.insert(owner_.end(), static_cast<std::size_t>(d.rows), static_cast<std::uint32_t>(s));
  }
  if (blocks.empty()) return;
  cv::vconcat(blocks, all_);
  // FLANN draws its tree randomisation from this thread's cv::theRNG(): seeding it for the
  // build makes the index (and every shortlist) a function of the inputs and params.seed;
  // the caller's generator state is restored afterwards.
  const cv::RNG saved = cv::theRNG();
  cv::theRNG() = cv::RNG(params_.seed);
  index_ = std::make_unique<cv::flann::Index>(all_, cv::flann::KDTreeIndexParams(params_.kd_trees),
                                              cvflann::FLANN_DIST_L2);
  cv::theRNG() = saved;
}

SimilarityIndex::~SimilarityIndex() = default;
SimilarityIndex::SimilarityIndex(SimilarityIndex&&) noexcept = default;
SimilarityIndex& SimilarityIndex::operator=(SimilarityIndex&&) noexcept = default;

std::vector<ScanCandidate> SimilarityIndex::shortlist(const cv::Mat& query) const {
  std::vector<ScanCandidate> votes(counts_.size());
  for (std::size_t s = 0; s < votes.size(); ++s) votes[s].reference = s;
  if (!index_ || query.rows == 0) return {};
  const int k = std::min(params_.neighbours, all_.rows);
  cv::Mat indices, dists;
  index_->knnSearch(query, indices, dists, k, cv::flann::SearchParams(params_.checks));
  std::vector<std::uint32_t> seen;
  for (int q = 0; q < indices.rows; ++q) {
    // One vote per scan per query row: a place seen by several reference scans votes
    // for each of them, and the exact stage then decides between them.
    seen.clear();
    for (int j = 0; j < k; ++j) {
      const int r = indices.at<int>(q, j);
      if (r < 0 || r >= all_.rows) continue;
      const std::uint32_t s = owner_[static_cast<std::size_t>(r)];
      if (std::find(seen.begin(), seen.end(), s) != seen.end()) continue;
      seen.push_back(s);
      ++votes[s].votes;
    }
  }
  std::stable_sort(votes.begin(), votes.end(), [](const ScanCandidate& a, const ScanCandidate& b) {
    return a.votes > b.votes;
  });
  votes.resize(std::min(votes.size(), params_.shortlist));
  return votes;
}

std::vector<ScanCandidate> SimilarityIndex::rank(const cv::Mat& query) const {
  std::vector<ScanCandidate> c = shortlist(query);
  for (auto& cand : c) {
    const int s = static_cast<int>(cand.reference);
    const cv::Mat ref =
        all_.rowRange(offsets_[static_cast<std::size_t>(s)],
                      offsets_[static_cast<std::size_t>(s)] + counts_[static_cast<std::size_t>(s)]);
    cand.matches = match_features(query, ref, params_.match).size();
    // Eq. 1 over the pooled images of both scans (Sec. III-B).
    cand.similarity = similarity(cand.matches, static_cast<std::size_t>(query.rows),
                                 static_cast<std::size_t>(ref.rows));
  }
  std::stable_sort(c.begin(), c.end(), [](const ScanCandidate& a, const ScanCandidate& b) {
    return a.similarity > b.similarity;
  });
  return c;
}

}  // namespace patrol
