#include "storage/model_repository.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <numeric>
#include <random>
#include <thread>

#include "core/model/model_serialisation.hpp"
#include "core/ndt/colour_ndt.hpp"
#include "storage/migrations.hpp"
#include "storage/scan_repository.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

// A floor of 20 x 12 m with a few boxes on it, coloured in stripes, so the model has
// thousands of Gaussians spread over many tiles.
PointCloud synthetic_room(int points, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> x(0.0F, 20.0F), y(0.0F, 12.0F), z(0.0F, 1.0F);
  std::normal_distribution<float> noise(0.0F, 0.005F);
  PointCloud cloud;
  for (int i = 0; i < points; ++i) {
    const float px = x(rng);
    const float py = y(rng);
    // Every third metre in x carries a 1 m high wall; elsewhere the floor.
    const bool wall = static_cast<int>(px) % 3 == 0;
    const Eigen::Vector3f p(px, py, wall ? z(rng) : noise(rng));
    const auto shade = static_cast<std::uint8_t>(40 + 50 * (static_cast<int>(py) % 4));
    cloud.push_back(p, Rgb{shade, static_cast<std::uint8_t>(255 - shade), 90});
  }
  return cloud;
}

std::vector<ReferenceScanRecord> two_reference_scans() {
  return {{0, std::nullopt, R"({"x":0})", R"([[0,0,1]])", {1, 2, 3}},
          {1, std::nullopt, R"({"x":1})", R"([[1,0,1]])", {}}};
}

void expect_bitwise_equal(const NdtScores& a, const NdtScores& b) {
  ASSERT_EQ(a.size(), b.size());
  // memcmp, not ==: NaN scores (no model) must match too.
  EXPECT_EQ(std::memcmp(a.spatial.data(), b.spatial.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(a.colour.data(), b.colour.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(a.spatial_status, b.spatial_status);
  EXPECT_EQ(a.colour_status, b.colour_status);
}

TEST(ModelRepository, StoredModelScoresBitForBitLikeTheOriginal) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("lab", R"({"cell_size":0.5})", 10.0);
  EXPECT_EQ(m.status, ModelStatus::kRecording);

  const NdtBuildResult built = build_colour_ndt(synthetic_room(200000, 1));
  ASSERT_GT(built.model.gaussians().size(), 1000U);
  const std::vector<std::uint8_t> visibility{9, 8, 7};
  models.store_built(m.id, built.model, visibility, {}, two_reference_scans(), 20.0);

  const ColourNdt loaded = models.load_ndt(m.id);
  EXPECT_EQ(loaded.gaussians().size(), built.model.gaussians().size());
  EXPECT_EQ(loaded.serialise(), built.model.serialise());
  const PointCloud probe = synthetic_room(20000, 2);
  expect_bitwise_equal(loaded.query(probe), built.model.query(probe));

  const ModelRecord ready = *models.find(m.id);
  EXPECT_EQ(ready.status, ModelStatus::kReady);
  ASSERT_TRUE(ready.bounds.has_value());
  EXPECT_NEAR(ready.bounds->min().x(), 0.0, 1e-9);
  EXPECT_NEAR(ready.bounds->max().x(), 20.0, 1e-9);
  EXPECT_EQ(*models.load_visibility(m.id), visibility);
  const auto scans = models.reference_scans(m.id);
  ASSERT_EQ(scans.size(), 2U);
  EXPECT_EQ(scans[0].record, (std::vector<std::uint8_t>{1, 2, 3}));
  EXPECT_TRUE(scans[1].record.empty());
  EXPECT_EQ(scans[1].pose_json, R"({"x":1})");
}

TEST(ModelRepository, RegionLoadReadsOnlyNearbyTilesAndScoresAsTheWholeModel) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("lab", "{}", 0.0);
  const NdtBuildResult built = build_colour_ndt(synthetic_room(200000, 3));
  models.store_built(m.id, built.model, {}, {}, {}, 1.0);

  const NdtRegion whole = models.load_ndt_region(
      m.id, Eigen::AlignedBox3f(Eigen::Vector3f(-1, -1, -1), Eigen::Vector3f(21, 13, 2)));
  const Eigen::AlignedBox3f around(Eigen::Vector3f(7.2F, 5.1F, -0.5F),
                                   Eigen::Vector3f(9.8F, 7.9F, 1.5F));
  const NdtRegion part = models.load_ndt_region(m.id, around);
  // 20 x 12 m in 4 m tiles is 15 tiles; the 2.6 x 2.8 m box (plus a 0.5 m margin) meets 4.
  EXPECT_EQ(whole.tiles_read, 15U);
  EXPECT_EQ(part.tiles_read, 4U);
  EXPECT_LT(part.bytes_read * 3, whole.bytes_read);

  // Points inside the region score exactly as on the whole model, neighbours included.
  PointCloud inside;
  const PointCloud probe = synthetic_room(50000, 4);
  for (std::size_t i = 0; i < probe.size(); ++i) {
    if (around.contains(probe.positions[i])) inside.push_back(probe.positions[i], probe.colours[i]);
  }
  ASSERT_GT(inside.size(), 500U);
  expect_bitwise_equal(part.ndt.query(inside), built.model.query(inside));
}

TEST(ModelRepository, EmptyModelKeepsItsParameters) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("empty", "{}", 0.0);
  NdtParams params;
  params.cell_size = 0.25;
  models.store_built(m.id, ColourNdt(params, {}), {}, {}, {}, 1.0);
  const ColourNdt loaded = models.load_ndt(m.id);
  EXPECT_TRUE(loaded.empty());
  EXPECT_DOUBLE_EQ(loaded.params().cell_size, 0.25);
  EXPECT_FALSE(models.find(m.id)->bounds.has_value());
}

TEST(ModelRepository, NamesAreUniqueAndErrorsNameTheProblem) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("lab", "{}", 0.0);
  try {
    models.create("lab", "{}", 1.0);
    FAIL() << "a second model named lab was created";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kConstraint);
    EXPECT_NE(std::string(e.what()).find("'lab'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(models.create("", "{}", 1.0), StorageError);
  try {
    models.load_ndt(m.id);
    FAIL() << "an unbuilt model loaded";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kNotFound);
    EXPECT_NE(std::string(e.what()).find("not been built"), std::string::npos) << e.what();
  }
  try {
    models.set_status(m.id + 100, ModelStatus::kFailed, "x", 1.0);
    FAIL() << "an unknown model changed state";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kNotFound);
  }
  models.set_status(m.id, ModelStatus::kFailed, std::string("registration diverged"), 2.0);
  const ModelRecord failed = *models.find_by_name("lab");
  EXPECT_EQ(failed.status, ModelStatus::kFailed);
  EXPECT_EQ(failed.error.value_or(""), "registration diverged");
  EXPECT_EQ(to_json(failed)["status"], "failed");
}

TEST(ModelRepository, RebuildAndRemoveLeaveNoOrphanTiles) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("lab", "{}", 0.0);
  const NdtBuildResult built = build_colour_ndt(synthetic_room(50000, 5));
  const std::vector<std::uint8_t> one{1}, two{2};
  models.store_built(m.id, built.model, one, {}, two_reference_scans(), 1.0);
  models.store_built(m.id, built.model, two, {}, two_reference_scans(), 2.0);
  const auto tile_rows = [&db] {
    return db.read([](SQLite::Database& c) {
      return c
          .execAndGet(
              "SELECT (SELECT count(*) FROM model_tiles) * 1000 + "
              "(SELECT count(*) FROM model_tile_bounds)")
          .getInt64();
    });
  };
  const std::int64_t after_rebuild = tile_rows();
  EXPECT_EQ(after_rebuild / 1000 - 2, after_rebuild % 1000);  // header + visibility unbounded
  EXPECT_EQ(*models.load_visibility(m.id), std::vector<std::uint8_t>{2});
  EXPECT_EQ(models.reference_scans(m.id).size(), 2U);
  models.remove(m.id);
  EXPECT_EQ(tile_rows(), 0);
  EXPECT_FALSE(models.find(m.id).has_value());
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(ModelRepository, ListsNewestFirstInPages) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  for (int i = 0; i < 5; ++i) models.create("m" + std::to_string(i), "{}", i);
  const Page<ModelRecord> first = models.list(3, std::nullopt);
  ASSERT_EQ(first.items.size(), 3U);
  EXPECT_EQ(first.items[0].name, "m4");
  ASSERT_TRUE(first.next_cursor.has_value());
  const Page<ModelRecord> second = models.list(3, first.next_cursor);
  ASSERT_EQ(second.items.size(), 2U);
  EXPECT_EQ(second.items[1].name, "m0");
  EXPECT_FALSE(second.next_cursor.has_value());
}

TEST(ModelRepository, ReadersSeeTheOldModelOrTheNewOneWhileAWriterStores) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const ModelRecord m = models.create("lab", "{}", 0.0);
  const NdtBuildResult a = build_colour_ndt(synthetic_room(60000, 6));
  const NdtBuildResult b = build_colour_ndt(synthetic_room(90000, 7));
  models.store_built(m.id, a.model, {}, {}, {}, 1.0);
  const std::size_t na = a.model.gaussians().size();
  const std::size_t nb = b.model.gaussians().size();
  ASSERT_NE(na, nb);

  std::atomic<bool> done{false};
  std::atomic<int> reads{0};
  std::atomic<int> torn{0};
  std::vector<std::thread> readers;
  for (int r = 0; r < 3; ++r) {
    readers.emplace_back([&] {
      while (!done) {
        const std::size_t n = models.load_ndt(m.id).gaussians().size();
        if (n != na && n != nb) ++torn;
        ++reads;
      }
    });
  }
  for (int i = 0; i < 6; ++i) {
    models.store_built(m.id, (i % 2 == 0 ? b : a).model, {}, {}, {}, 2.0 + i);
  }
  done = true;
  for (auto& t : readers) t.join();
  EXPECT_EQ(torn.load(), 0);
  EXPECT_GT(reads.load(), 3);
}

// A reference model of two stops over the synthetic room, with made-up SIFT-like features:
// the repository keeps bytes, so the features need not come from images.
ReferenceModel two_stop_model() {
  std::mt19937 rng(3);
  std::uniform_int_distribution<unsigned> byte(0, 255);
  std::vector<ModelScanInfo> info(2);
  std::vector<ReferenceScan> scans(2);
  for (int k = 0; k < 2; ++k) {
    ModelScanInfo& i = info[static_cast<std::size_t>(k)];
    i.id = "stop-" + std::to_string(k);
    i.T_model_robot = Eigen::Translation3d(4.0 * k, 1.0, 0.0) *
                      Eigen::AngleAxisd(0.5 * k, Eigen::Vector3d::UnitZ());
    i.sensor_origin = {0.0, 0.0, 1.1};
    i.placement = k == 0 ? TourPlacement::kFirst : TourPlacement::kRegistered;
    i.registration_trusted = k == 1;
    ReferenceScan& s = scans[static_cast<std::size_t>(k)];
    s.points = synthetic_room(3000, 10 + static_cast<unsigned>(k));
    s.features.scan_id = i.id;
    s.features.descriptors.create(300, 128, CV_8U);
    for (int r = 0; r < 300; ++r) {
      for (int c = 0; c < 128; ++c)
        s.features.descriptors.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(byte(rng));
      s.features.pixels.emplace_back(r, 2 * r);
      s.features.image_index.push_back(static_cast<std::uint16_t>(r % 3));
      s.features.positions.emplace_back(0.01F * static_cast<float>(r), 1.0F, 2.0F);
      s.features.has_position.push_back(r % 4 == 0 ? 0 : 1);
    }
  }
  return {ModelSettings{}, std::move(info), std::move(scans),
          build_colour_ndt(synthetic_room(50000, 2)).model};
}

TEST(ModelRepository, AWholeReferenceModelComesBackEqual) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  ScanRepository raw(db);
  const std::int64_t raw_id = raw.insert({0, ScanKind::kLaser, 1.0, "{}", std::nullopt, {7, 7}});
  const ModelRecord m = models.create("lab", "{}", 1.0);
  const ReferenceModel model = two_stop_model();
  VisibilityMap visibility;
  for (std::size_t k = 0; k < model.size(); ++k) {
    visibility.insert_scan(model.info(k).sensor_origin_model().cast<float>(),
                           model.scans()[k].points.positions);
  }
  const std::vector<std::optional<std::int64_t>> raw_ids{raw_id, std::nullopt};
  models.store_model(m.id, model, visibility, raw_ids, 2.0);

  const ReferenceModel back = models.load_model(m.id);
  EXPECT_EQ(serialise_model(back), serialise_model(model));  // every part, byte for byte
  EXPECT_EQ(*models.load_visibility(m.id), visibility.serialise());
  EXPECT_EQ(models.find(m.id)->status, ModelStatus::kReady);

  const std::vector<ReferenceScanRecord> records = models.reference_scans(m.id);
  ASSERT_EQ(records.size(), 2U);
  EXPECT_EQ(records[0].scan_id, raw_id);
  EXPECT_FALSE(records[1].scan_id);
  const nlohmann::json pose = nlohmann::json::parse(records[1].pose_json);
  EXPECT_DOUBLE_EQ(pose.at("x").get<double>(), 4.0);
  EXPECT_NEAR(pose.at("yaw").get<double>(), 0.5, 1e-12);
  EXPECT_EQ(nlohmann::json::parse(records[1].sensor_origin_json),
            nlohmann::json::parse("[[4.0, 1.0, 1.1]]"));

  EXPECT_THROW(models.store_model(m.id, model, visibility, std::span(raw_ids).first(1), 3.0),
               std::invalid_argument);
}

TEST(ModelRepository, LoadingAModelThatCannotBeLoadedSaysWhy) {
  TempDir dir;
  Database db(dir / "p.db");
  ModelRepository models(db);
  const auto kind_of = [&](std::int64_t id) {
    try {
      models.load_model(id);
    } catch (const StorageError& e) {
      EXPECT_NE(std::string(e.what()).find("model " + std::to_string(id)), std::string::npos)
          << e.what();
      return e.kind();
    }
    return StorageErrorKind::kOther;
  };
  EXPECT_EQ(kind_of(99), StorageErrorKind::kNotFound);
  const ModelRecord recording = models.create("new", "{}", 1.0);
  EXPECT_EQ(kind_of(recording.id), StorageErrorKind::kNotFound);
  const ModelRecord ndt_only = models.create("ndt", "{}", 1.0);
  models.store_built(ndt_only.id, build_colour_ndt(synthetic_room(5000, 4)).model, {}, {},
                     two_reference_scans(), 2.0);
  EXPECT_EQ(kind_of(ndt_only.id), StorageErrorKind::kNotFound);

  const ModelRecord damaged = models.create("damaged", "{}", 1.0);
  models.store_model(damaged.id, two_stop_model(), VisibilityMap{},
                     std::vector<std::optional<std::int64_t>>(2), 2.0);
  db.write([&](SQLite::Database& tx) {
    tx.exec("UPDATE model_scans SET record = substr(record, 1, 100) WHERE model_id = " +
            std::to_string(damaged.id) + " AND seq = 1");
  });
  EXPECT_EQ(kind_of(damaged.id), StorageErrorKind::kCorrupt);

  // An NDT of an older byte format (the version field, bytes 4-7) is no damage: the
  // message says to build the model again, which its stored scans allow.
  const ModelRecord outdated = models.create("outdated", "{}", 1.0);
  models.store_model(outdated.id, two_stop_model(), VisibilityMap{},
                     std::vector<std::optional<std::int64_t>>(2), 2.0);
  const auto rewrite_ndt_tiles = [&](const std::string& bytes_expr) {
    db.write([&](SQLite::Database& tx) {
      tx.exec("UPDATE model_tiles SET bytes = " + bytes_expr +
              " WHERE kind = 'ndt' AND model_id = " + std::to_string(outdated.id));
    });
  };
  rewrite_ndt_tiles("substr(bytes, 1, 4) || x'02000000' || substr(bytes, 9)");
  EXPECT_EQ(kind_of(outdated.id), StorageErrorKind::kOutdated);
  try {
    models.load_model(outdated.id);
    ADD_FAILURE() << "an outdated model loaded";
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("build it again"), std::string::npos) << e.what();
  }
  // Damage to the same field's neighbours is still damage.
  rewrite_ndt_tiles("x'00000000' || substr(bytes, 5)");
  EXPECT_EQ(kind_of(outdated.id), StorageErrorKind::kCorrupt);
}

// A model stored by schema version 1 (NDT tiles and features-only reference scans) comes
// through the migration to version 2 with its NDT intact, and says it must be rebuilt for
// registration rather than failing later.
TEST(ModelRepository, AVersionOneModelSurvivesTheMigration) {
  TempDir dir;
  const NdtBuildResult built = build_colour_ndt(synthetic_room(20000, 5));
  const std::vector<std::uint8_t> header = ColourNdt(built.model.params(), {}).serialise();
  const std::vector<std::uint8_t> whole = built.model.serialise();
  {
    SQLite::Database raw((dir / "p.db").string(), SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE);
    migrate(raw, 1);
    raw.exec(
        "INSERT INTO models(id, name, status, created_at, updated_at) VALUES (1, 'old', "
        "'ready', 1, 1)");
    for (const auto* bytes : {&header, &whole}) {
      SQLite::Statement q(raw,
                          "INSERT INTO model_tiles(model_id, kind, bytes) VALUES (1, 'ndt', ?)");
      q.bind(1, bytes->data(), static_cast<int>(bytes->size()));
      q.exec();
    }
    raw.exec("INSERT INTO model_tile_bounds VALUES (2, -100, 100, -100, 100, -100, 100)");
    raw.exec(
        "INSERT INTO model_scans(model_id, seq, pose_json, sensor_origin_json, features) "
        "VALUES (1, 0, '{}', '[]', x'010203')");
  }
  Database db(dir / "p.db");
  EXPECT_EQ(db.schema_version(), latest_schema_version());
  ModelRepository models(db);
  EXPECT_EQ(models.load_ndt(1).serialise(), whole);  // the R*Tree still finds its tile
  EXPECT_EQ(models.reference_scans(1).at(0).record, (std::vector<std::uint8_t>{1, 2, 3}));
  try {
    models.load_model(1);
    FAIL() << "a version 1 model loaded for registration";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kNotFound);
  }
  EXPECT_TRUE(db.integrity_problems().empty());
}

TEST(ScanRepository, RawScansRoundTrip) {
  TempDir dir;
  Database db(dir / "p.db");
  ScanRepository scans(db);
  std::vector<std::uint8_t> raw(300000);
  std::iota(raw.begin(), raw.end(), std::uint8_t{0});
  const std::int64_t id =
      scans.insert({0, ScanKind::kRgbd, 5.0, R"({"x":1})", std::string(R"({"x":1.01})"), raw});
  const ScanRecord back = *scans.find(id);
  EXPECT_EQ(back.kind, ScanKind::kRgbd);
  EXPECT_EQ(back.raw, raw);
  EXPECT_EQ(back.true_pose_json.value_or(""), R"({"x":1.01})");
  EXPECT_EQ(*scans.raw_bytes(id), 300000);
  EXPECT_FALSE(scans.find(id + 1).has_value());
}

}  // namespace
}  // namespace patrol::storage
