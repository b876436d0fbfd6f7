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
  MatchParams match;          ///< Sec. III-A matching on the shortlist
};

/// One candidate reference scan for a query scan.
struct ScanCandidate {
  std::size_t reference = 0;  ///< index into the reference scans
  int votes = 0;              ///< query rows with a k-nearest descriptor in this scan
  std::size_t matches = 0;    ///< Sec. III-A matches (exact stage only)
  double similarity = 0.0;    ///< Eq. 1 over the pooled images (exact stage only)
};

/// The similarity filter of Sec. III-B without a linear scan over the model: one FLANN
/// kd-tree index over every reference scan's descriptors; each query descriptor votes for
/// the scans among its k nearest, and only the best-voted scans get the paper's matching.
class SimilarityIndex {
 public:
  /// `descriptors[s]`: the pooled CV_32F descriptors of reference scan s (copied).
  SimilarityIndex(std::span<const cv::Mat> descriptors, SimilarityIndexParams params = {});
  ~SimilarityIndex();
  SimilarityIndex(SimilarityIndex&&) noexcept;
  SimilarityIndex& operator=(SimilarityIndex&&) noexcept;

  std::size_t scan_count() const { return counts_.size(); }

  /// The `params.shortlist` scans with the most votes, most first (ties: lower index).
  std::vector<ScanCandidate> shortlist(const cv::Mat& query) const;

  /// The shortlist re-ranked by Eq. 1 with the exact Sec. III-A matching, best first;
  /// the first entry is S_r* of Sec. III-B.
  std::vector<ScanCandidate> rank(const cv::Mat& query) const;

 private:
  SimilarityIndexParams params_;
  cv::Mat all_;                       // every reference descriptor, scan after scan
  std::vector<std::uint32_t> owner_;  // reference scan of each row of all_
  std::vector<int> offsets_;          // first row of each scan in all_
  std::vector<int> counts_;           // rows of each scan
  std::unique_ptr<cv::flann::Index> index_;
};

}  // namespace patrol
