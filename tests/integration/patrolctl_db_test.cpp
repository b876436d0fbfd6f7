// patrolctl with a patrold database instead of model files (issue 6): a tour of the real
// living-room RGB-D frames built into a database by name, checked, and the tour registered
// against the stored model, as the daemon will.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/unit/storage/temp_dir.hpp"

namespace {

using patrol::testing::TempDir;

struct CommandResult {
  int code = -1;
  std::string output;
};

// Runs patrolctl with `args` (a shell word list of our own paths), stdout and stderr joined.
CommandResult patrolctl(const std::string& args) {
  const std::string command = std::string(PATROLCTL_BINARY) + " " + args + " 2>&1";
  CommandResult r;
  FILE* pipe = ::popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buffer[4096];
  while (const std::size_t n = std::fread(buffer, 1, sizeof buffer, pipe))
    r.output.append(buffer, n);
  const int status = ::pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(PatrolctlDb, ATourBuiltIntoADatabaseRegistersAgainstTheStoredModel) {
  TempDir dir;
  const std::string room = std::string(PATROL_TESTDATA_DIR) + "/real-rgbd/living-room";
  const std::string tour = (dir / "tour").string();
  const std::string db = (dir / "patrol.db").string();
  CommandResult r = patrolctl("dataset import-rgbd --in " + room + " --out " + tour +
                              " --intrinsics 518,519,325.5,253.5 --depth-scale 1000");
  ASSERT_EQ(r.code, 0) << r.output;

  // 640x480 frames want the lower SIFT contrast threshold (as model_builder_test).
  const std::string build_json = (dir / "build.json").string();
  r = patrolctl("model build --dataset " + tour + " --db " + db +
                " --name room --sift-contrast 0.02 --json " + build_json);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("stored as model 1 'room'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("with its 5 tour scans"), std::string::npos) << r.output;
  // The build's JSON records how the tour was colourised (patrolctl eval's --reuse-model
  // compares it with what it is asked for).
  const nlohmann::json built = nlohmann::json::parse(std::ifstream(build_json));
  EXPECT_EQ(built.at("colourise").at("laser_shadow"), true) << built.at("colourise").dump();
  EXPECT_EQ(built.at("summary").at("scans").get<int>(), 5);

  r = patrolctl("db check --db " + db);
  EXPECT_EQ(r.code, 0) << r.output;

  const std::string json = (dir / "register.json").string();
  r = patrolctl("register --db " + db + " --model room --dataset " + tour + " --json " + json);
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(json));
  // Each tour frame is in the model: the similarity filter picks it and registers it onto
  // itself, so every one is trusted and lands within a millimetre of itself (the imported
  // frames carry no true poses to grade against).
  EXPECT_EQ(j.at("summary").at("total").get<int>(), 5);
  EXPECT_EQ(j.at("summary").at("trusted").get<int>(), 5);
  for (const auto& s : j.at("scans")) {
    EXPECT_EQ(s.at("reference_scan"), s.at("scan"));
    const auto t = s.at("T_ref_current").at("translation_m").get<std::vector<double>>();
    EXPECT_LT(std::hypot(t[0], t[1], t[2]), 1e-3) << s.dump();
  }

  // The same name again is refused, and the stored model is untouched.
  r = patrolctl("model build --dataset " + tour + " --db " + db + " --name room");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("already holds a model named 'room'"), std::string::npos) << r.output;
  r = patrolctl("register --db " + db + " --model kitchen --dataset " + tour);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("holds no model named 'kitchen'"), std::string::npos) << r.output;
  r = patrolctl("model build --dataset " + tour + " --db " + db);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--db and --name go together"), std::string::npos) << r.output;

  // Retention by hand: a model's reference scans always stay, even with nothing allowed.
  r = patrolctl("db prune --db " + db + " --days 0 --max-bytes 1 --min-free-bytes 0");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find(": 0 raw patrol scans, 0 difference clouds"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("what remains is always kept"), std::string::npos) << r.output;
  r = patrolctl("db info --db " + db);
  EXPECT_NE(r.output.find("  scans: 5\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(" of data, "), std::string::npos) << r.output;
  r = patrolctl("db prune --db " + db + " --days -1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("must be >= 0"), std::string::npos) << r.output;

  // Without the laser-shadow test the record says so.
  const std::string plain_json = (dir / "plain.json").string();
  r = patrolctl("model build --dataset " + tour + " --out " + (dir / "plain.bin").string() +
                " --sift-contrast 0.02 --no-laser-shadow --json " + plain_json);
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json plain = nlohmann::json::parse(std::ifstream(plain_json));
  EXPECT_EQ(plain.at("colourise").at("laser_shadow"), false) << plain.at("colourise").dump();
}

}  // namespace
