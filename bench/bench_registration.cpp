// Time per patrol scan of the registration stages (issue 4): features (SIFT and keypoint
// depth), keypoint depth alone, the similarity filter and the whole registration against
// 22 and 1000 reference scans. Run by hand (docs/registration.md has the figures):
//
//   PATROL_BENCH_MODEL=ref.model PATROL_BENCH_DATASET=patrol_dir
//   build/bench/bench_registration --benchmark_min_time=1   (both on one line)
//
// MODEL is `patrolctl model build` of the reference tour, DATASET a recorded patrol (its
// first scan is the one timed). Without them only the living-room benchmarks run. Times
// are wall ("real") and the process's CPU over all threads ("cpu"): on a shared machine
// the CPU time is the honest figure for what a scan costs.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <memory>
#include <numeric>
#include <random>

#include "core/depth/depth_interpolation.hpp"
#include "core/features/scan_features.hpp"
#include "core/model/model_serialisation.hpp"
#include "core/registration/registration.hpp"
#include "core/scan/colourise.hpp"
#include "hardware/dataset/dataset.hpp"
#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

// ---- the paper's rig: a simulated patrol scan against a model of the reference tour ----

struct SimSetup {
  std::unique_ptr<ReferenceModel> model;
  Scan scan;
  ScanFeatures features;
  // The model's scans followed by 1000 - 22 distractors: each a reference scan's
  // descriptors with the 128 entries permuted per distractor (SIFT's value statistics,
  // but no true match with anything), no points.
  std::vector<ReferenceScan> large;
  std::unique_ptr<SimilarityIndex> large_index;
};

const SimSetup* sim_setup() {
  static const std::unique_ptr<SimSetup> setup = []() -> std::unique_ptr<SimSetup> {
    const char* model_file = std::getenv("PATROL_BENCH_MODEL");
    const char* dataset = std::getenv("PATROL_BENCH_DATASET");
    if (!model_file || !dataset) return nullptr;
    auto s = std::make_unique<SimSetup>();
    std::ifstream in(model_file, std::ios::binary);
    const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in),
                                          std::istreambuf_iterator<char>()};
    s->model = std::make_unique<ReferenceModel>(deserialise_model(bytes));
    const DatasetReader reader(dataset);
    s->scan = colourise(reader.read(0), reader.info().calibration);
    s->features = extract_features(s->scan, s->model->settings().features);
    const auto refs = s->model->scans();
    s->large.assign(refs.begin(), refs.end());
    std::mt19937 rng(7);
    std::vector<int> perm(128);
    for (std::size_t k = s->large.size(); k < 1000; ++k) {
      std::iota(perm.begin(), perm.end(), 0);
      std::shuffle(perm.begin(), perm.end(), rng);
      const cv::Mat& src = refs[k % refs.size()].features.descriptors;
      ReferenceScan d;
      d.features.scan_id = "distractor-" + std::to_string(k);
      d.features.descriptors.create(src.rows, 128, src.type());
      for (int c = 0; c < 128; ++c)
        src.col(perm[static_cast<std::size_t>(c)]).copyTo(d.features.descriptors.col(c));
      const auto n = static_cast<std::size_t>(src.rows);
      d.features.pixels.assign(n, Eigen::Vector2f::Zero());
      d.features.image_index.assign(n, 0);
      d.features.positions.assign(n, Eigen::Vector3f::Zero());
      d.features.has_position.assign(n, 0);
      s->large.push_back(std::move(d));
    }
    std::vector<cv::Mat> desc;
    for (const auto& r : s->large) desc.push_back(r.features.descriptors);
    s->large_index = std::make_unique<SimilarityIndex>(desc, s->model->settings().similarity);
    return s;
  }();
  return setup.get();
}

bool need_sim(benchmark::State& state) {
  if (sim_setup()) return true;
  state.SkipWithError("set PATROL_BENCH_MODEL and PATROL_BENCH_DATASET (see the file's head)");
  return false;
}

void BM_SimFeatures(benchmark::State& state) {  // SIFT + PLIC keypoint depth, 7 images
  if (!need_sim(state)) return;
  const SimSetup& s = *sim_setup();
  std::size_t n = 0, with = 0;
  for (auto _ : state) {
    const ScanFeatures f = extract_features(s.scan, s.model->settings().features);
    n = f.size();
    with = f.count_with_position();
  }
  state.counters["keypoints"] = static_cast<double>(n);
  state.counters["with_3d"] = static_cast<double>(with);
}
BENCHMARK(BM_SimFeatures)->Unit(benchmark::kMillisecond)->UseRealTime()->MeasureProcessCPUTime();

void BM_SimKeypointDepth(benchmark::State& state) {  // Sec. III-C alone: 7 images
  if (!need_sim(state)) return;
  const SimSetup& s = *sim_setup();
  const FeatureParams& fp = s.model->settings().features;
  const auto method = static_cast<DepthInterpolation>(state.range(0));
  for (auto _ : state) {
    int found = 0;
    for (std::size_t k = 0; k < s.scan.images.size(); ++k) {
      const ScanImage& im = s.scan.images[k];
      const DepthInterpolator interp(project_points(s.scan.points, im, fp.min_depth_m), im.bgr,
                                     fp.depth);
      for (std::size_t i = 0; i < s.features.size(); ++i) {
        if (s.features.image_index[i] != k) continue;
        found += interp.depth_at(s.features.pixels[i].cast<double>(), method) ? 1 : 0;
      }
    }
    benchmark::DoNotOptimize(found);
  }
}
BENCHMARK(BM_SimKeypointDepth)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_SimSimilarityFilter(benchmark::State& state) {  // Sec. III-B: shortlist + Eq. 1
  if (!need_sim(state)) return;
  const SimSetup& s = *sim_setup();
  const SimilarityIndex& index = state.range(0) == 22 ? s.model->index() : *s.large_index;
  std::size_t best = 0;
  for (auto _ : state) best = index.rank(s.features.descriptors).front().reference;
  state.counters["scans"] = static_cast<double>(index.scan_count());
  state.counters["chose_a_real_scan"] = best < s.model->size() ? 1.0 : 0.0;
}
BENCHMARK(BM_SimSimilarityFilter)
    ->Arg(22)
    ->Arg(1000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_SimRegister(benchmark::State& state) {  // similarity filter + pose (Sec. III-B..D)
  if (!need_sim(state)) return;
  const SimSetup& s = *sim_setup();
  const bool small = state.range(0) == 22;
  const std::span<const ReferenceScan> refs = small ? s.model->scans() : s.large;
  const SimilarityIndex& index = small ? s.model->index() : *s.large_index;
  bool trusted = false;
  for (auto _ : state) {
    trusted = register_to_references(s.features, s.scan.points, refs, index).trusted;
  }
  state.counters["trusted"] = trusted ? 1.0 : 0.0;
}
BENCHMARK(BM_SimRegister)
    ->Arg(22)
    ->Arg(1000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

// ---- the living-room RGB-D frames (640x480, always available) ----

void BM_LivingRoomFeatures(benchmark::State& state) {  // SIFT + RGB-D depth, one image
  const Scan scan = testdata::living_room_frame(4);
  std::size_t n = 0;
  for (auto _ : state) n = extract_features(scan).size();
  state.counters["keypoints"] = static_cast<double>(n);
}
BENCHMARK(BM_LivingRoomFeatures)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

void BM_LivingRoomKeypointDepth(benchmark::State& state) {
  // Laser-like readings (every 8th row, 4th column of the depth) and the frame's
  // keypoints: the Sec. III-C step of a laser scan, one image.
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
BENCHMARK(BM_LivingRoomKeypointDepth)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

cv::Mat random_descriptors(int n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  cv::Mat d(n, 128, CV_32F);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 128; ++j) d.at<float>(i, j) = u(rng);
    cv::normalize(d.row(i), d.row(i), 512.0);
  }
  return d;
}

void BM_SyntheticSimilarityFilter(benchmark::State& state) {
  // Random SIFT-like descriptors (the worst case for kd-trees: no structure):
  // state.range(0) reference scans of 400 each, a query of 1500 of which 300 are scan
  // N/2's.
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
BENCHMARK(BM_SyntheticSimilarityFilter)
    ->Arg(22)
    ->Arg(1000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MeasureProcessCPUTime();

}  // namespace
}  // namespace patrol

BENCHMARK_MAIN();
