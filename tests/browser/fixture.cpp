// browser_fixture: puts into a patrold database what the browser tests need and the API
// has no way to create (an alarm as detection raises it, through storage with its event).
//   browser_fixture raise-alarm DB X [KIND]   prints the new alarm's id
#include <cstdio>
#include <cstdlib>
#include <string>

#include "storage/alarm_repository.hpp"
#include "storage/database.hpp"

int main(int argc, char** argv) {
  if (argc < 4 || std::string(argv[1]) != "raise-alarm") {
    std::fprintf(stderr, "usage: browser_fixture raise-alarm DB X [KIND]\n");
    return 2;
  }
  try {
    patrol::storage::Database db(argv[2]);
    db.write([](SQLite::Database& tx) {
      tx.exec(
          "INSERT OR IGNORE INTO models(id, name, status, created_at, updated_at) "
          "VALUES (1, 'fixture', 'ready', 0, 0)");
    });
    const double x = std::strtod(argv[3], nullptr);
    patrol::storage::Alarm a;
    a.model_id = 1;
    a.kind = argc > 4 ? argv[4] : "appeared";
    a.centroid = {x, 1.0, 0.2};
    a.size_m = 0.5;
    a.score = 0.8;
    const auto raised = patrol::storage::AlarmRepository(db).raise(a, 0.3, 1.8e9 + x);
    std::printf("%lld\n", static_cast<long long>(raised.alarm.id));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "browser_fixture: %s\n", e.what());
    return 1;
  }
}
