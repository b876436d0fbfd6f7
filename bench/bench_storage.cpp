// Storage of reference models (issue 6): write and read time and database size for a
// model of 22 reference scans (the paper's tour) and one of 1000, and the bytes read
// when loading the region around one pose of the large model. Run by hand:
//   build/bench/bench_storage --benchmark_min_time=1
// With PATROL_BENCH_MODEL=FILE (a model of `patrolctl model build`, e.g. paper_lab's tour)
// the real model is stored and loaded whole too (store_model / load_model).
// The NDT is a synthetic building (floor and walls, coloured) of the size a tour of that
// many stops covers; reference scans carry `kFeatureBytes` of serialised features each
// (1500 SIFT keypoints: 128-byte descriptor, 3D position, pixel).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>

#include "core/detection/model_views.hpp"
#include "core/model/model_serialisation.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "storage/model_repository.hpp"

namespace patrol::storage {
namespace {

constexpr std::size_t kFeatureBytes = 1500 * (128 + 3 * 4 + 2 * 4);

// A building of `rooms` rooms of 6 x 6 m in a row of corridors: floor points and 2.5 m
// walls around each room, about 2500 points per square metre of floor.
PointCloud building(int rooms, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  std::normal_distribution<float> noise(0.0F, 0.005F);
  PointCloud cloud;
  const int per_row = 10;
  for (int r = 0; r < rooms; ++r) {
    const float x0 = 6.0F * static_cast<float>(r % per_row);
    const float y0 = 6.0F * static_cast<float>(r / per_row);
    const auto shade = static_cast<std::uint8_t>(60 + 17 * (r % 10));
    for (int i = 0; i < 60000; ++i) {
      cloud.push_back({x0 + 6.0F * u(rng), y0 + 6.0F * u(rng), noise(rng)}, {shade, 120, 90});
    }
    for (int i = 0; i < 40000; ++i) {
      const float along = 6.0F * u(rng);
      const float z = 2.5F * u(rng);
      const bool x_wall = i % 2 == 0;
      cloud.push_back(
          {x_wall ? x0 + noise(rng) : x0 + along, x_wall ? y0 + along : y0 + noise(rng), z},
          {200, shade, 40});
    }
  }
  return cloud;
}

struct Fixture {
  ColourNdt ndt;
  std::vector<ReferenceScanRecord> scans;
};

const Fixture& fixture(int scans) {
  static std::map<int, Fixture> cache;
  auto it = cache.find(scans);
  if (it != cache.end()) return it->second;
  // One room per stop of the paper's tour is generous; for 1000 stops, one per 4 stops.
  const int rooms = scans <= 22 ? 4 : scans / 4;
  Fixture f{build_colour_ndt(building(rooms, 7)).model, {}};
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int s = 0; s < scans; ++s) {
    std::vector<std::uint8_t> features(kFeatureBytes);
    for (auto& b : features) b = static_cast<std::uint8_t>(byte(rng));
    f.scans.push_back(
        {s, std::nullopt, R"({"x":0,"y":0,"yaw":0})", "[[0,0,1]]", std::move(features)});
  }
  return cache.emplace(scans, std::move(f)).first->second;
}

std::filesystem::path fresh_db() {
  const auto path = std::filesystem::temp_directory_path() / "patrol_bench_storage.db";
  for (const char* suffix : {"", "-wal", "-shm"}) std::filesystem::remove(path.string() + suffix);
  return path;
}

void BM_StoreModel(benchmark::State& state) {
  const Fixture& f = fixture(static_cast<int>(state.range(0)));
  std::uintmax_t bytes = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const auto path = fresh_db();
    state.ResumeTiming();
    {
      Database db(path);
      ModelRepository models(db);
      const auto m = models.create("bench", "{}", 0.0);
      models.store_built(m.id, f.ndt, {}, {}, f.scans, 1.0);
      db.checkpoint();
    }
    bytes = std::filesystem::file_size(path);
  }
  state.counters["db_MB"] = static_cast<double>(bytes) / 1e6;
  state.counters["gaussians"] = static_cast<double>(f.ndt.gaussians().size());
}
BENCHMARK(BM_StoreModel)->Arg(22)->Arg(1000)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_LoadModel(benchmark::State& state) {
  const int scans = static_cast<int>(state.range(0));
  const bool region = state.range(1) != 0;
  const Fixture& f = fixture(scans);
  const auto path = fresh_db();
  Database db(path);
  ModelRepository models(db);
  const auto m = models.create("bench", "{}", 0.0);
  models.store_built(m.id, f.ndt, {}, {}, f.scans, 1.0);
  // The region one stop sees: 8 m of laser range around a pose in the middle.
  const Eigen::Vector3f centre(15.0F, 9.0F, 1.0F);
  const Eigen::AlignedBox3f around(centre - Eigen::Vector3f(8, 8, 3),
                                   centre + Eigen::Vector3f(8, 8, 3));
  std::size_t bytes = 0, gaussians = 0;
  for (auto _ : state) {
    if (region) {
      const NdtRegion r = models.load_ndt_region(m.id, around);
      bytes = r.bytes_read;
      gaussians = r.ndt.gaussians().size();
    } else {
      const NdtRegion r = models.load_ndt_region(
          m.id,
          Eigen::AlignedBox3f(Eigen::Vector3f::Constant(-1e6F), Eigen::Vector3f::Constant(1e6F)));
      bytes = r.bytes_read;
      gaussians = r.ndt.gaussians().size();
      benchmark::DoNotOptimize(models.reference_scans(m.id).size());
    }
  }
  state.counters["ndt_bytes_read"] = static_cast<double>(bytes);
  state.counters["gaussians"] = static_cast<double>(gaussians);
  state.counters["model_gaussians"] = static_cast<double>(f.ndt.gaussians().size());
}
BENCHMARK(BM_LoadModel)
    ->ArgsProduct({{22, 1000}, {0, 1}})
    ->ArgNames({"scans", "region"})
    ->Unit(benchmark::kMillisecond);

// A model built by patrolctl, stored whole with its visibility map, then loaded whole.
void BM_RealModel(benchmark::State& state, const std::string& file, bool store) {
  std::ifstream in(file, std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), {}};
  const ReferenceModel model = deserialise_model(bytes);
  const VisibilityMap visibility = build_visibility(model);
  const std::vector<std::optional<std::int64_t>> no_raw(model.size());
  const auto path = std::filesystem::temp_directory_path() / "patrol_bench_real_model.db";
  std::uintmax_t db_bytes = 0;
  for (auto _ : state) {
    if (store) {
      state.PauseTiming();
      for (const char* suffix : {"", "-wal", "-shm"})
        std::filesystem::remove(path.string() + suffix);
      state.ResumeTiming();
    }
    Database db(path);
    ModelRepository models(db);
    if (store) {
      const auto m = models.create("lab", "{}", 0.0);
      models.store_model(m.id, model, visibility, no_raw, 1.0);
      db.checkpoint();
    } else {
      const auto m = models.find_by_name("lab");
      benchmark::DoNotOptimize(models.load_model(m->id).size());
      benchmark::DoNotOptimize(models.load_visibility(m->id)->size());
    }
    db_bytes = std::filesystem::file_size(path);
  }
  state.counters["scans"] = static_cast<double>(model.size());
  state.counters["model_file_MB"] = static_cast<double>(bytes.size()) / 1e6;
  state.counters["visibility_MB"] = static_cast<double>(visibility.serialise().size()) / 1e6;
  state.counters["db_MB"] = static_cast<double>(db_bytes) / 1e6;
}

}  // namespace
}  // namespace patrol::storage

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (const char* file = std::getenv("PATROL_BENCH_MODEL")) {
    // Store first: the load case reads the database the store case left.
    benchmark::RegisterBenchmark("BM_RealModel/store", patrol::storage::BM_RealModel,
                                 std::string(file), true)
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3);
    benchmark::RegisterBenchmark("BM_RealModel/load", patrol::storage::BM_RealModel,
                                 std::string(file), false)
        ->Unit(benchmark::kMillisecond)
        ->Iterations(5);
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
