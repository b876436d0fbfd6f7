// Cost of the visibility map and of detecting one scan, on a ray-cast 10 x 6 x 3 m room
// with furniture at the paper's laser density (0.25 deg across the line, 0.5 deg between
// lines, tilt -40..+30 deg: ~200k returns a scan). Run by hand:
//   build/bench/bench_detection --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
// (docs/visibility.md and docs/detection.md list the figures). items_per_second is returns
// (rays before dedupe) per second.

#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/colour/illumination.hpp"
#include "core/detection/change_detector.hpp"
#include "core/detection/fusion.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "core/visibility/free_space.hpp"
#include "core/visibility/surface_samples.hpp"
#include "core/visibility/visibility_map.hpp"
#include "tests/support/synthetic_room.hpp"

namespace patrol {
namespace {

using synthetic::Room;
using synthetic::solid;

Room lab(bool changed) {
  Room r = synthetic::shell({10.0, 6.0, 3.0});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> x(0.5, 9.0);
  std::uniform_real_distribution<double> y(0.5, 5.0);
  std::uniform_real_distribution<double> s(0.3, 1.0);
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d lo(x(rng), y(rng), 0.0);
    const Eigen::Vector3d size(s(rng), s(rng), s(rng) * 1.2);
    const auto c = static_cast<std::uint8_t>(40 + 15 * i);
    if (changed && i == 3) continue;  // removed
    r.add("box" + std::to_string(i), lo, lo + size,
          solid({c, static_cast<std::uint8_t>(255 - c), 90}));
  }
  if (changed) r.add("new", {4.0, 3.0, 0.0}, {4.4, 3.3, 0.5}, solid({220, 200, 40}));
  return r;
}

constexpr double kSensorHeight = 1.0;

std::vector<Eigen::Vector3d> origins() {
  std::vector<Eigen::Vector3d> o;
  for (double px : {1.5, 3.5, 5.5, 7.5, 9.0}) {
    for (double py : {1.5, 4.5}) o.emplace_back(px, py, kSensorHeight);
  }
  return o;
}

// A scan at the paper's density: 0.25 deg x 0.5 deg, tilt -40..+30 deg, all round.
PointCloud laser_scan(const Room& room, const Eigen::Vector3d& o, std::uint32_t seed) {
  PointCloud c = synthetic::scan_grid(room, o, 0.25, 0.5, 0.01, seed, -30.0, 40.0);
  return c;
}

struct Fixture {
  std::vector<PointCloud> reference;  // model frame
  ColourNdt ndt;
  VisibilityMap visibility;
  SurfaceSamples surfaces;  // the pass samples and the free space, as the daemon builds them
  FreeSpace free_space;
  PointCloud current;
  Eigen::Vector3d current_origin{5.0, 3.0, kSensorHeight};

  Fixture() {
    const Room room = lab(false);
    PointCloud all;
    std::uint32_t seed = 1;
    for (const Eigen::Vector3d& o : origins()) {
      reference.push_back(laser_scan(room, o, seed++));
      visibility.insert_scan(o.cast<float>(), reference.back().positions);
      surfaces.insert(reference.back().positions);
      free_space.insert_scan(o.cast<float>(), reference.back().positions);
      PointCloud c = reference.back();
      c.fields.clear();
      all.append(c);
    }
    normalise_illumination(all);
    ndt = build_colour_ndt(all).model;
    current = laser_scan(lab(true), current_origin, 99);
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

void BM_VisibilityInsert(benchmark::State& state) {
  const Fixture& f = fixture();
  VisibilityParams p;
  p.ray_dedupe_m = static_cast<double>(state.range(0)) / 1000.0;
  p.voxel_size = static_cast<double>(state.range(1)) / 1000.0;
  std::size_t returns = 0;
  std::size_t rays = 0;
  std::size_t voxels = 0;
  std::size_t bytes = 0;
  std::size_t memory = 0;
  for (auto _ : state) {
    VisibilityMap map(p);
    returns = 0;
    for (std::size_t k = 0; k < f.reference.size(); ++k) {
      const VisibilityInsertStats s =
          map.insert_scan(origins()[k].cast<float>(), f.reference[k].positions);
      returns += s.returns;
    }
    rays = map.rays();
    voxels = map.voxel_count();
    memory = map.memory_bytes();
    state.PauseTiming();
    bytes = map.serialise().size();
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(returns));
  state.counters["returns"] = static_cast<double>(returns);
  state.counters["rays"] = static_cast<double>(rays);
  state.counters["voxels"] = static_cast<double>(voxels);
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["bytes_per_voxel"] = static_cast<double>(bytes) / static_cast<double>(voxels);
  state.counters["memory_bytes"] = static_cast<double>(memory);
}
// (dedupe mm, voxel mm)
BENCHMARK(BM_VisibilityInsert)
    ->Args({0, 100})
    ->Args({50, 100})
    ->Args({25, 50})
    ->Args({100, 200})
    ->Unit(benchmark::kMillisecond);

// Arg: 0 the paper's (no visibility), 1 visibility alone (the Gaussians confirm passes,
// no free space), 2 the daemon's detector (visibility, pass samples, free space).
void BM_DetectScan(benchmark::State& state) {
  const Fixture& f = fixture();
  DetectionParams p;
  p.use_visibility = state.range(0) != 0;
  const bool full = state.range(0) == 2;
  const ChangeDetector detector(f.ndt, &f.visibility, {}, p, full ? &f.surfaces : nullptr,
                                full ? &f.free_space : nullptr);
  Scan scan;
  scan.id = "current";
  scan.points = f.current;
  scan.sensor_origin = f.current_origin;
  std::size_t regions = 0;
  for (auto _ : state) {
    const ScanDetection d = detector.detect(scan, Transform::Identity());
    regions = d.regions.size();
    benchmark::DoNotOptimize(d.labels.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(scan.points.size()));
  state.counters["points"] = static_cast<double>(scan.points.size());
  state.counters["regions"] = static_cast<double>(regions);
}
BENCHMARK(BM_DetectScan)->Arg(2)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace patrol

BENCHMARK_MAIN();
