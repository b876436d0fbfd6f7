// Writes models (NDT tiles and their R*Tree bounds), detections with regions, and alarms
// (with their events and outbox rows) into a database as fast as it can, printing
// "alarm <id>" after each alarm's transaction committed. The crash-safety test kills it
// with SIGKILL at random moments.
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>

#include "core/ndt/colour_ndt.hpp"
#include "storage/alarm_repository.hpp"
#include "storage/detection_repository.hpp"
#include "storage/model_repository.hpp"
#include "storage/webhook_repository.hpp"

namespace {

// A 6 x 6 m floor: with 1 m tiles, 36 tiles per store, so a kill often lands inside one.
patrol::ColourNdt small_model(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> xy(0.0F, 6.0F);
  std::normal_distribution<float> z(0.0F, 0.01F);
  patrol::PointCloud cloud;
  for (int i = 0; i < 20000; ++i) cloud.push_back({xy(rng), xy(rng), z(rng)}, {120, 80, 60});
  return patrol::build_colour_ndt(cloud).model;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace patrol::storage;
  if (argc != 3) {
    std::fprintf(stderr, "usage: crash_writer DB SEED\n");
    return 2;
  }
  Database db(argv[1]);
  const unsigned seed = static_cast<unsigned>(std::strtoul(argv[2], nullptr, 10));
  WebhookRepository hooks(db);
  if (hooks.list().empty()) hooks.create({0, "http://127.0.0.1:9/h", "s", "*", 0, true}, 0);
  ModelRepository models(db);
  const std::optional<ModelRecord> existing = models.find_by_name("crash");
  const std::int64_t model = existing ? existing->id : models.create("crash", "{}", 0).id;
  const patrol::ColourNdt ndt = small_model(seed);
  const std::vector<std::uint8_t> visibility(32 * 1024, 7);
  const std::vector<ReferenceScanRecord> scans{{0, std::nullopt, "{}", "[]", {1, 2, 3}}};
  DetectionRepository detections(db);
  AlarmRepository alarms(db);
  for (int i = 0;; ++i) {
    models.store_built(model, ndt, visibility, {}, scans, double(i), ModelStoreParams{1.0});
    DetectionRecord d;
    d.model_id = model;
    d.registration_json = R"({"trusted":true})";
    d.cloud.assign(48 * 1024, 'c');
    std::vector<RegionRecord> regions{{0, "appeared", "{}", std::vector<std::uint8_t>(4096, 1),
                                       std::vector<std::uint8_t>(4096, 2)}};
    detections.insert(d, regions);
    Alarm a;
    a.model_id = model;
    a.region_id = regions[0].id;
    a.kind = "appeared";
    a.centroid = {double(i) * 2.0, double(seed % 100), 0.0};
    a.size_m = 0.3;
    a.score = 0.9;
    const RaiseResult r = alarms.raise(a, 0.5, double(i));
    std::printf("alarm %lld\n", static_cast<long long>(r.alarm.id));
    std::fflush(stdout);
  }
}
