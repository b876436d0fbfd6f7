#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <span>
#include <vector>

#include "core/registration/matching.hpp"

namespace cv::flann {
class Index;
}

namespace patrol {

struct SimilarityIndexParams {
  int kd_trees = 4;           ///< randomised kd-trees of the FLANN index
  int checks = 64;            ///< leaves visited per query (approximation vs time)
  int neighbours = 4;         ///< k nearest reference descriptors looked up per query row
  std::size_t shortlist = 5;  ///< scans, most votes first, that get the exact Eq. 1 matching
  std::uint32_t seed = 1;     ///< seeds FLANN's tree randomisation: the index is deterministic
  /// Descriptors of each reference scan in the voting index, evenly strided (0: all). The
  /// votes only rank scans for the shortlist, so a sample does; it bounds the index's
  /// memory (512 bytes a descriptor) for large models.
  int max_indexed_per_scan = 1000;
  MatchParams match;  ///< Sec. III-A matching on the shortlist
};

/// One candidate reference scan for a query scan.
struct ScanCandidate {
  std::size_t reference = 0;  ///< index into the reference scans
  int votes = 0;              ///< query rows with a k-nearest descriptor in this scan
  std::size_t matches = 0;    ///< Sec. III-A matches (second stage only)
  double similarity = 0.0;    ///< Eq. 1 over the pooled images (second stage only)
};

/// The similarity filter's choice: the candidates best first, and the Sec. III-A matches
/// of the query with the first (they are what the registration of S_r* starts from).
struct SimilarityRanking {
  std::vector<ScanCandidate> candidates;
  std::vector<FeatureMatch> best_matches;
};

/// The similarity filter of Sec. III-B without a linear scan over the model: one FLANN
/// kd-tree index over (a sample of) every reference scan's descriptors; each query
/// descriptor votes for the scans among its k nearest, and only the best-voted scans get
/// the paper's matching with all their descriptors.
class SimilarityIndex {
 public:
  /// `descriptors[s]`: the pooled descriptors (CV_8U or CV_32F) of reference scan s. The matrices
  /// are shared, not copied (cv::Mat reference counting): they must not be modified later.
  SimilarityIndex(std::span<const cv::Mat> descriptors, SimilarityIndexParams params = {});
  ~SimilarityIndex();
  SimilarityIndex(SimilarityIndex&&) noexcept;
  SimilarityIndex& operator=(SimilarityIndex&&) noexcept;

  std::size_t scan_count() const { return scans_.size(); }

  /// The `params.shortlist` scans with the most votes, most first (ties: lower index).
  std::vector<ScanCandidate> shortlist(const cv::Mat& query) const;

  /// The shortlist re-ranked by Eq. 1 with the Sec. III-A matching, best first; the first
  /// entry is S_r* of Sec. III-B.
  std::vector<ScanCandidate> rank(const cv::Mat& query) const {
    return rank_with_matches(query).candidates;
  }
  SimilarityRanking rank_with_matches(const cv::Mat& query) const;

  const SimilarityIndexParams& params() const { return params_; }

 private:
  SimilarityIndexParams params_;
  std::vector<cv::Mat> scans_;        // each reference scan's descriptors (shared)
  cv::Mat indexed_;                   // the sampled descriptors, scan after scan
  std::vector<std::uint32_t> owner_;  // reference scan of each row of indexed_
  std::unique_ptr<cv::flann::Index> index_;
};

}  // namespace patrol
