// Time per patrol scan of the registration stages (issue 4): features, keypoint depth,
// similarity filter (22 and 1000 reference scans) and pose. Run by hand:
//   build/bench/bench_registration --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <random>

#include "core/depth/depth_interpolation.hpp"
#include "core/features/scan_features.hpp"
#include "core/registration/registration.hpp"
#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

void BM_Features(benchmark::State& state) {  // SIFT + RGB-D depth, one 640x480 image
  const Scan scan = testdata::living_room_frame(4);
  std::size_t n = 0;
  for (auto _ : state) n = extract_features(scan).size();
  state.counters["keypoints"] = static_cast<double>(n);
}
BENCHMARK(BM_Features)->Unit(benchmark::kMillisecond);

void BM_KeypointDepth(benchmark::State& state) {
  // Laser-like readings (every 8th row, 4th column of the depth) and the frame's
  // keypoints: the Sec. III-C step of a laser scan, per image.
  const Scan scan = testdata::living_room_frame(4);
  const ScanFeatures f = extract_features(scan);
  const cv::Mat& d = scan.images[0].depth_m;
  std::vector<RangePixel> readings;
  for (int y = 0; y < d.rows; y += 8) {
    for (int x = 0; x < d.cols; x += 4) {
      if (d.at<float>(y, x) > 0.0F)
        readings.push_back({{double(x), double(y)}, double{d.at<float>(y, x)}});
    }
  }
  const auto method = static_cast<DepthInterpolation>(state.range(0));
  for (auto _ : state) {
    const DepthInterpolator interp(readings, scan.images[0].bgr);
    int found = 0;
    for (const auto& p : f.pixels) found += interp.depth_at(p.cast<double>(), method) ? 1 : 0;
    benchmark::DoNotOptimize(found);
  }
  state.counters["keypoints"] = static_cast<double>(f.size());
}
BENCHMARK(BM_KeypointDepth)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

cv::Mat random_descriptors(int n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  cv::Mat d(n, 128, CV_32F);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 128; ++j) d.at<float>(i, j) = u(rng);
    cv::normalize(d.row(i), d.row(i), 512.0);
  }
  return d;
}

void BM_SimilarityFilter(benchmark::State& state) {
  // Synthetic SIFT-like descriptors: state.range(0) reference scans of 400 each (memory
  // 400 x 512 B per scan), a query of 1500 (a real frame at contrast 0.02 has 1100-1900).
  std::mt19937 rng(1);
  std::vector<cv::Mat> refs;
  for (int s = 0; s < state.range(0); ++s) refs.push_back(random_descriptors(400, rng));
  cv::Mat query = refs[refs.size() / 2].rowRange(0, 300).clone();
  query.push_back(random_descriptors(1200, rng));
  const SimilarityIndex index(refs);
  std::size_t best = 0;
  for (auto _ : state) best = index.rank(query).front().reference;
  state.counters["right"] = best == refs.size() / 2 ? 1.0 : 0.0;
}
BENCHMARK(BM_SimilarityFilter)->Arg(22)->Arg(1000)->Unit(benchmark::kMillisecond);

void BM_Pose(benchmark::State& state) {  // matching + RANSAC + trimmed SVD + evidence
  FeatureParams fp;
  fp.contrast_threshold = 0.02;
  const Scan a = testdata::living_room_frame(4), b = testdata::living_room_frame(5);
  const ScanFeatures fa = extract_features(a, fp);
  const ReferenceScan ref{extract_features(b, fp), b.points};
  bool trusted = false;
  for (auto _ : state) trusted = register_pair(fa, a.points, ref).trusted;
  state.counters["trusted"] = trusted ? 1.0 : 0.0;
}
BENCHMARK(BM_Pose)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace patrol

BENCHMARK_MAIN();
