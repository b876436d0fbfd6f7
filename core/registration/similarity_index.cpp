#include "core/registration/similarity_index.hpp"

#include <algorithm>
#include <cassert>
#include <opencv2/core.hpp>
#include <opencv2/flann.hpp>

namespace patrol {

SimilarityIndex::SimilarityIndex(std::span<const cv::Mat> descriptors, SimilarityIndexParams params)
    : params_(params), scans_(descriptors.begin(), descriptors.end()) {
  int total = 0;
  for (const cv::Mat& d : scans_) {
    assert(d.empty() || d.type() == CV_32F || d.type() == CV_8U);
    const int cap = params_.max_indexed_per_scan;
    total += cap > 0 ? std::min(cap, d.rows) : d.rows;
  }
  if (total == 0) return;
  indexed_.create(total, scans_.front().cols > 0 ? scans_.front().cols : 128, CV_32F);
  owner_.reserve(static_cast<std::size_t>(total));
  int row = 0;
  for (std::size_t s = 0; s < scans_.size(); ++s) {
    const cv::Mat& d = scans_[s];
    const int cap = params_.max_indexed_per_scan;
    const int n = cap > 0 ? std::min(cap, d.rows) : d.rows;
    for (int i = 0; i < n; ++i) {
      // Evenly strided over the scan's rows (its images one after another).
      const auto r = static_cast<int>(static_cast<long long>(i) * d.rows / n);
      d.row(r).convertTo(indexed_.row(row++), CV_32F);
      owner_.push_back(static_cast<std::uint32_t>(s));
    }
  }
  // FLANN draws its tree randomisation from this thread's cv::theRNG(): seeding it for the
  // build makes the index (and every shortlist) a function of the inputs and params.seed;
  // the caller's generator state is restored afterwards.
  const cv::RNG saved = cv::theRNG();
  cv::theRNG() = cv::RNG(params_.seed);
  index_ = std::make_unique<cv::flann::Index>(
      indexed_, cv::flann::KDTreeIndexParams(params_.kd_trees), cvflann::FLANN_DIST_L2);
  cv::theRNG() = saved;
}

SimilarityIndex::~SimilarityIndex() = default;
SimilarityIndex::SimilarityIndex(SimilarityIndex&&) noexcept = default;
SimilarityIndex& SimilarityIndex::operator=(SimilarityIndex&&) noexcept = default;

std::vector<ScanCandidate> SimilarityIndex::shortlist(const cv::Mat& query) const {
  std::vector<ScanCandidate> votes(scans_.size());
  for (std::size_t s = 0; s < votes.size(); ++s) votes[s].reference = s;
  if (!index_ || query.rows == 0) return {};
  const int k = std::min(params_.neighbours, indexed_.rows);
  cv::Mat indices, dists;
  index_->knnSearch(as_float(query), indices, dists, k, cv::flann::SearchParams(params_.checks));
  std::vector<std::uint32_t> seen;
  for (int q = 0; q < indices.rows; ++q) {
    // One vote per scan per query row: a place seen by several reference scans votes
    // for each of them, and the exact stage then decides between them.
    seen.clear();
    for (int j = 0; j < k; ++j) {
      const int r = indices.at<int>(q, j);
      if (r < 0 || r >= indexed_.rows) continue;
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

SimilarityRanking SimilarityIndex::rank_with_matches(const cv::Mat& query) const {
  SimilarityRanking out;
  out.candidates = shortlist(query);
  std::vector<std::vector<FeatureMatch>> matches(out.candidates.size());
  for (std::size_t c = 0; c < out.candidates.size(); ++c) {
    ScanCandidate& cand = out.candidates[c];
    const cv::Mat& ref = scans_[cand.reference];
    matches[c] = match_features(query, ref, params_.match);
    cand.matches = matches[c].size();
    // Eq. 1 over the pooled images of both scans (Sec. III-B).
    cand.similarity = similarity(cand.matches, static_cast<std::size_t>(query.rows),
                                 static_cast<std::size_t>(ref.rows));
  }
  std::vector<std::size_t> order(out.candidates.size());
  for (std::size_t c = 0; c < order.size(); ++c) order[c] = c;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return out.candidates[a].similarity > out.candidates[b].similarity;
  });
  std::vector<ScanCandidate> sorted;
  sorted.reserve(order.size());
  for (const std::size_t c : order) sorted.push_back(out.candidates[c]);
  out.candidates = std::move(sorted);
  if (!order.empty()) out.best_matches = std::move(matches[order.front()]);
  return out;
}

}  // namespace patrol
