// Colour 3D-NDT build and query throughput on a synthetic coloured room, and the PCL peer
// (pcl::VoxelGridCovariance) on the same points when PCL is installed. Run by hand:
//   build/bench/bench_ndt --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
// (docs/ndt.md lists the figures). Every case reports points/s as items_per_second.

#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "core/cloud/point_cloud.hpp"
#include "core/colour/illumination.hpp"
#include "core/ndt/colour_ndt.hpp"

#ifdef PATROL_HAVE_PCL
#include <pcl/filters/voxel_grid_covariance.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#endif

namespace patrol {
namespace {

// A 12 x 8 x 3 m room: floor with 0.3 m two-colour tiles, ceiling, four walls with a
// colour gradient and posters, and 12 boxes of furniture (5 visible faces each). Each
// rectangle is sampled on a jittered raster, row by row, like the scan lines of a
// tilting laser; 5 mm range noise, 3 RGB units of camera noise, colours normalised.
struct Rect {
  Eigen::Vector3d o, a, b;
  int paint;  // 0 tiles, 1 wall, 2.. solid colours
};

Rgb paint_at(const Rect& r, double u, double v) {
  if (r.paint == 0) {
    const Eigen::Vector3d p = r.o + u * r.a + v * r.b;
    const bool dark =
        (static_cast<int>(std::floor(p.x() / 0.3)) + static_cast<int>(std::floor(p.y() / 0.3))) %
            2 !=
        0;
    return dark ? Rgb{90, 70, 60} : Rgb{200, 190, 170};
  }
  if (r.paint == 1) {
    const bool poster = std::fmod(u * 6.0, 1.0) < 0.3 && v > 0.4 && v < 0.7;
    if (poster) return Rgb{30, 90, 200};
    return Rgb{static_cast<std::uint8_t>(180 + 40 * u), 170,
               static_cast<std::uint8_t>(150 - 40 * v)};
  }
  static const Rgb kSolid[] = {{150, 40, 40}, {40, 120, 60}, {200, 180, 60}, {80, 80, 90}};
  return kSolid[r.paint % 4];
}

std::vector<Rect> room_rects() {
  using V = Eigen::Vector3d;
  const double L = 12, W = 8, H = 3;
  std::vector<Rect> rects = {
      {V(0, 0, 0), V(L, 0, 0), V(0, W, 0), 0},  // floor
      {V(0, 0, H), V(L, 0, 0), V(0, W, 0), 3},  // ceiling
      {V(0, 0, 0), V(L, 0, 0), V(0, 0, H), 1}, {V(0, W, 0), V(L, 0, 0), V(0, 0, H), 1},
      {V(0, 0, 0), V(0, W, 0), V(0, 0, H), 1}, {V(L, 0, 0), V(0, W, 0), V(0, 0, H), 1},
  };
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(0.5, 10.5), size(0.4, 1.5);
  for (int i = 0; i < 12; ++i) {
    const V o(pos(rng), std::min(pos(rng), 6.0), 0.0);
    const V d(size(rng), size(rng), size(rng));
    const int p = 2 + i;
    rects.push_back({o + V(0, 0, d.z()), V(d.x(), 0, 0), V(0, d.y(), 0), p});  // top
    rects.push_back({o, V(d.x(), 0, 0), V(0, 0, d.z()), p});
    rects.push_back({o + V(0, d.y(), 0), V(d.x(), 0, 0), V(0, 0, d.z()), p});
    rects.push_back({o, V(0, d.y(), 0), V(0, 0, d.z()), p});
    rects.push_back({o + V(d.x(), 0, 0), V(0, d.y(), 0), V(0, 0, d.z()), p});
  }
  return rects;
}

PointCloud make_room(std::size_t n, std::uint32_t seed) {
  const std::vector<Rect> rects = room_rects();
  double area = 0;
  for (const Rect& r : rects) area += r.a.cross(r.b).norm();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> jitter(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  PointCloud cloud;
  cloud.colours.reserve(n);  // marks the cloud as coloured before reserve()
  cloud.reserve(n);
  for (const Rect& r : rects) {
    const double share = r.a.cross(r.b).norm() / area * static_cast<double>(n);
    const double aspect = r.a.norm() / r.b.norm();
    const auto nu = static_cast<int>(std::max(1.0, std::round(std::sqrt(share * aspect))));
    const auto nv = static_cast<int>(std::max(1.0, std::round(share / nu)));
    const Eigen::Vector3d normal = r.a.cross(r.b).normalized();
    for (int j = 0; j < nv; ++j) {
      for (int i = 0; i < nu; ++i) {
        const double u = (i + jitter(rng)) / nu;
        const double v = (j + jitter(rng)) / nv;
        const Eigen::Vector3d p = r.o + u * r.a + v * r.b + 0.005 * gauss(rng) * normal;
        const Rgb c = paint_at(r, u, v);
        const auto noisy = [&](std::uint8_t x) {
          return static_cast<std::uint8_t>(std::clamp(std::lround(x + 3.0 * gauss(rng)), 0L, 255L));
        };
        cloud.push_back(p.cast<float>(), Rgb{noisy(c.r), noisy(c.g), noisy(c.b)});
      }
    }
  }
  normalise_illumination(cloud);
  return cloud;
}

// Clouds and models are made once per size and shared by the cases.
const PointCloud& room(std::size_t n, std::uint32_t seed) {
  static std::map<std::pair<std::size_t, std::uint32_t>, PointCloud> cache;
  auto it = cache.find({n, seed});
  if (it == cache.end()) it = cache.emplace(std::make_pair(n, seed), make_room(n, seed)).first;
  return it->second;
}

// Parameters of a case: cell (mm), spatial splitting, colour (statistics and splits).
NdtParams params_of(std::int64_t cell_mm, bool split, bool colour) {
  NdtParams p;
  p.cell_size = static_cast<double>(cell_mm) / 1000.0;
  p.split = split;
  p.colour = colour;
  return p;
}

const ColourNdt& model(std::size_t n, std::int64_t cell_mm, bool split_colour) {
  static std::map<std::tuple<std::size_t, std::int64_t, bool>, ColourNdt> cache;
  const auto key = std::make_tuple(n, cell_mm, split_colour);
  auto it = cache.find(key);
  if (it == cache.end()) {
    const NdtParams p = params_of(cell_mm, split_colour, split_colour);
    it = cache.emplace(key, build_colour_ndt(room(n, 1), p).model).first;
  }
  return it->second;
}

int thread_count(std::int64_t arg) {
  return arg > 0 ? static_cast<int>(arg)
                 : static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
}

// Runs body(first, last) over [0, n) split into `threads` ranges.
// Not inlined, so that a profiler can single out the measured work
// (valgrind --tool=callgrind --toggle-collect='*parallel_ranges*').
template <typename Body>
[[gnu::noinline]] void parallel_ranges(std::size_t n, int threads, const Body& body) {
  if (threads == 1) {
    body(std::size_t{0}, n);
    return;
  }
  std::vector<std::thread> pool;
  const auto t = static_cast<std::size_t>(threads);
  for (std::size_t k = 0; k < t; ++k) pool.emplace_back(body, n * k / t, n * (k + 1) / t);
  for (std::thread& th : pool) th.join();
}

// Runs the build's tasks on `threads` threads, as the daemon's job pool would.
NdtTaskRunner thread_runner(int threads) {
  return [threads](std::size_t count, const std::function<void(std::size_t)>& task) {
    std::atomic<std::size_t> next{0};
    const auto work = [&] {
      for (std::size_t i = next++; i < count; i = next++) task(i);
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (std::thread& th : pool) th.join();
  };
}

// Args: points, cell (mm), split, colour, threads (0: all).
void NdtBuild(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const PointCloud& cloud = room(n, 1);
  const NdtParams p = params_of(state.range(1), state.range(2) != 0, state.range(3) != 0);
  const int threads = thread_count(state.range(4));
  const NdtTaskRunner run = thread_runner(threads);
  NdtBuildStats stats;
  for (auto _ : state) {
    NdtBuildResult r = threads == 1 ? build_colour_ndt(cloud, p) : build_colour_ndt(cloud, p, run);
    stats = r.stats;
    benchmark::DoNotOptimize(r.model);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
  state.counters["gaussians"] = static_cast<double>(stats.gaussians);
  state.counters["cells"] = static_cast<double>(stats.model_cells);
  state.counters["splits"] = static_cast<double>(stats.spatial_splits);
  state.counters["colour_splits"] = static_cast<double>(stats.colour_splits);
  state.counters["threads"] = threads;
}

// Args: points, cell (mm), split_colour (the model: 0 plain NDT, 1 split and colour),
// neighbours (0 own cell, 1 near corner, 2 all 26), threads (0: all). A second sampling
// of the room against the model of the first.
void NdtQuery(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const ColourNdt& m = model(n, state.range(1), state.range(2) != 0);
  const PointCloud& cloud = room(n, 2);
  NdtQueryParams q;
  q.neighbours = static_cast<NeighbourCandidates>(state.range(3));
  const int threads = thread_count(state.range(4));
  NdtScores out;
  out.resize(n);
  for (auto _ : state) {
    parallel_ranges(n, threads, [&](std::size_t first, std::size_t last) {
      m.query(cloud, first, last, q, out);
    });
    benchmark::DoNotOptimize(out.spatial.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
  state.counters["threads"] = threads;
  // The room is unchanged: most points should score low. Means over scored points;
  // `unscored` counts the rest (no model nearby, or a plain model's absent colour).
  double spatial = 0.0;
  double colour = 0.0;
  std::size_t spatial_n = 0;
  std::size_t colour_n = 0;
  std::size_t flagged = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (out.spatial_status[i] == ScoreStatus::kScored) {
      spatial += static_cast<double>(out.spatial[i]);
      ++spatial_n;
    }
    if (out.colour_status[i] == ScoreStatus::kScored) {
      colour += static_cast<double>(out.colour[i]);
      ++colour_n;
    }
    flagged += out.spatial[i] > 0.5F || out.colour[i] > 0.5F ? 1U : 0U;
  }
  state.counters["mean_spatial"] =
      spatial / static_cast<double>(std::max<std::size_t>(spatial_n, 1));
  state.counters["mean_colour"] = colour / static_cast<double>(std::max<std::size_t>(colour_n, 1));
  state.counters["unscored_spatial"] = static_cast<double>(n - spatial_n) / static_cast<double>(n);
  state.counters["flagged"] = static_cast<double>(flagged) / static_cast<double>(n);
}

#ifdef PATROL_HAVE_PCL
pcl::PointCloud<pcl::PointXYZ>::Ptr pcl_room(std::size_t n, std::uint32_t seed) {
  static std::map<std::pair<std::size_t, std::uint32_t>, pcl::PointCloud<pcl::PointXYZ>::Ptr> cache;
  auto& c = cache[{n, seed}];
  if (!c) {
    c.reset(new pcl::PointCloud<pcl::PointXYZ>);
    for (const Eigen::Vector3f& p : room(n, seed).positions) c->push_back({p.x(), p.y(), p.z()});
  }
  return c;
}

// Args: points, cell (mm). The plain build: mean, covariance, eigen-regularised inverse
// per voxel, no kd-tree (searchable = false, the cheapest PCL offers).
void PclBuild(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto cloud = pcl_room(n, 1);
  const auto s = static_cast<float>(state.range(1)) / 1000.0F;
  for (auto _ : state) {
    pcl::VoxelGridCovariance<pcl::PointXYZ> grid;
    grid.setLeafSize(s, s, s);
    grid.setMinPointPerVoxel(5);
    grid.setInputCloud(cloud);
    pcl::PointCloud<pcl::PointXYZ> out;
    grid.filter(out, false);
    benchmark::DoNotOptimize(out.size());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
}

// Args: points, cell (mm), threads (0: all). getLeaf + Mahalanobis per point, into an
// array of scores like ours.
void PclQuery(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  const auto s = static_cast<float>(state.range(1)) / 1000.0F;
  pcl::VoxelGridCovariance<pcl::PointXYZ> grid;
  grid.setLeafSize(s, s, s);
  grid.setMinPointPerVoxel(5);
  grid.setInputCloud(pcl_room(n, 1));
  pcl::PointCloud<pcl::PointXYZ> voxels;
  grid.filter(voxels, false);
  const auto query = pcl_room(n, 2);
  const int threads = thread_count(state.range(2));
  std::vector<float> scores(n);
  for (auto _ : state) {
    parallel_ranges(n, threads, [&](std::size_t first, std::size_t last) {
      for (std::size_t i = first; i < last; ++i) {
        pcl::PointXYZ p = (*query)[i];
        const auto* leaf = grid.getLeaf(p);
        float score = std::numeric_limits<float>::quiet_NaN();
        if (leaf != nullptr && leaf->getPointCount() >= 5) {
          const Eigen::Vector3d d = p.getVector3fMap().cast<double>() - leaf->getMean();
          score = static_cast<float>(-std::expm1(-d.dot(leaf->getInverseCov() * d)));
        }
        scores[i] = score;
      }
    });
    benchmark::DoNotOptimize(scores.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
  state.counters["threads"] = threads;
}
#endif

// 1 M points: enough iterations for stable medians; 10 M: one iteration per repetition.
// The machine is shared: a single-thread case's rate is per CPU second of its thread
// (what it would get alone on a core), an all-threads case's per wall second (the only
// clock that sees the other threads). `rest` ends with the threads argument when the
// case has one.
void add(const char* name, void (*fn)(benchmark::State&), const std::vector<std::string>& names,
         std::vector<std::vector<std::int64_t>> rest) {
  rest.insert(rest.begin(), {0});
  const bool threaded = names.back() == "threads";
  for (bool big : {false, true}) {
    rest.front() = {big ? 10'000'000 : 1'000'000};
    for (std::int64_t threads :
         threaded ? std::vector<std::int64_t>{1, 0} : std::vector<std::int64_t>{1}) {
      if (threaded) rest.back() = {threads};
      auto* b = benchmark::RegisterBenchmark(name, fn);
      b->ArgNames(names)->ArgsProduct(rest)->Unit(benchmark::kMillisecond);
      if (threads != 1) b->UseRealTime();
      if (big) b->Iterations(1);
    }
  }
}

void register_all() {
  add("NdtBuild", NdtBuild, {"points", "cell_mm", "split", "colour", "threads"},
      {{500, 250}, {0, 1}, {0, 1}, {1, 0}});
  add("NdtQuery", NdtQuery, {"points", "cell_mm", "split_colour", "neighbours", "threads"},
      {{500, 250}, {0, 1}, {0, 1, 2}, {1, 0}});
#ifdef PATROL_HAVE_PCL
  // PCL's VoxelGridCovariance builds on one thread only.
  add("PclBuild", PclBuild, {"points", "cell_mm"}, {{500, 250}});
  add("PclQuery", PclQuery, {"points", "cell_mm", "threads"}, {{500, 250}, {1, 0}});
#endif
}

}  // namespace
}  // namespace patrol

int main(int argc, char** argv) {
  patrol::register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
