// Writes alarms (with their events and outbox rows) and large blobs into a database as
// fast as it can, printing "alarm <id>" after each alarm's transaction committed. The
// crash-safety test kills it with SIGKILL at random moments.
#include <SQLiteCpp/Statement.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "storage/alarm_repository.hpp"
#include "storage/webhook_repository.hpp"

int main(int argc, char** argv) {
  using namespace patrol::storage;
  if (argc != 3) {
    std::fprintf(stderr, "usage: crash_writer DB SEED\n");
    return 2;
  }
  Database db(argv[1]);
  const unsigned seed = static_cast<unsigned>(std::strtoul(argv[2], nullptr, 10));
  std::srand(seed);
  WebhookRepository hooks(db);
  if (hooks.list().empty()) hooks.create({0, "http://127.0.0.1:9/h", "s", "*", 0, true}, 0);
  const std::int64_t model = db.write([](SQLite::Database& c) {
    c.exec(
        "INSERT OR IGNORE INTO models(name, status, created_at, updated_at) "
        "VALUES ('crash', 'building', 0, 0)");
    return c.execAndGet("SELECT id FROM models WHERE name = 'crash'").getInt64();
  });
  AlarmRepository alarms(db);
  const std::string blob(64 * 1024, 'n');
  for (int i = 0;; ++i) {
    // A model tile with its bounds: two tables that must stay in step.
    db.write([&](SQLite::Database& c) {
      SQLite::Statement tile(c,
                             "INSERT INTO model_tiles(model_id, kind, bytes) VALUES (?, 'ndt', ?)");
      tile.bind(1, model);
      tile.bind(2, blob.data(), static_cast<int>(blob.size()));
      tile.exec();
      SQLite::Statement bounds(c, "INSERT INTO model_tile_bounds VALUES (?, 0, 1, 0, 1, 0, 1)");
      bounds.bind(1, c.getLastInsertRowid());
      bounds.exec();
    });
    Alarm a;
    a.model_id = model;
    a.kind = "appeared";
    a.centroid = {double(i) * 2.0, double(seed % 100), 0.0};
    a.size_m = 0.3;
    a.score = 0.9;
    const RaiseResult r = alarms.raise(a, 0.5, double(i));
    std::printf("alarm %lld\n", static_cast<long long>(r.alarm.id));
    std::fflush(stdout);
  }
}
