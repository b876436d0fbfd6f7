#include "core/visibility/visibility_map.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>
#include <tuple>
#include <vector>

#include "core/visibility/voxel_traversal.hpp"
#include "tests/support/synthetic_room.hpp"

namespace patrol {
namespace {

using Key = std::tuple<int, int, int>;

std::vector<CellIndex> traversed(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double s,
                                 std::vector<std::pair<double, double>>* ts = nullptr) {
  std::vector<CellIndex> cells;
  traverse_voxels(a, b, 1.0 / s, [&](const CellIndex& c, double t0, double t1) {
    cells.push_back(c);
    if (ts != nullptr) ts->emplace_back(t0, t1);
    return true;
  });
  return cells;
}

TEST(VoxelTraversal, AxisAlignedSegmentVisitsEachVoxelOnceWithContiguousFractions) {
  std::vector<std::pair<double, double>> ts;
  const auto cells = traversed({0.05, 0.05, 0.05}, {0.55, 0.05, 0.05}, 0.1, &ts);
  ASSERT_EQ(cells.size(), 6U);
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(cells[static_cast<std::size_t>(i)], (CellIndex{i, 0, 0}));
  }
  EXPECT_DOUBLE_EQ(ts.front().first, 0.0);
  EXPECT_DOUBLE_EQ(ts.back().second, 1.0);
  // The first boundary (x = 0.1) is a tenth of the 0.5 m segment in.
  EXPECT_NEAR(ts.front().second, 0.1, 1e-12);
  for (std::size_t i = 1; i < ts.size(); ++i) EXPECT_DOUBLE_EQ(ts[i].first, ts[i - 1].second);
}

TEST(VoxelTraversal, MatchesDenseSamplingOnGenericSegments) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-2.0, 2.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d a(uni(rng), uni(rng), uni(rng));
    const Eigen::Vector3d b(uni(rng), uni(rng), uni(rng));
    const auto cells = traversed(a, b, 0.1);
    // Each step moves to a face neighbour, so the count is the Manhattan distance + 1.
    const Eigen::Vector3d fa = (a / 0.1).array().floor();
    const Eigen::Vector3d fb = (b / 0.1).array().floor();
    EXPECT_EQ(cells.size(), static_cast<std::size_t>((fb - fa).cwiseAbs().sum() + 1.5));
    std::set<Key> visited;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      visited.insert({cells[i].x, cells[i].y, cells[i].z});
      if (i > 0) {
        const int step = std::abs(cells[i].x - cells[i - 1].x) +
                         std::abs(cells[i].y - cells[i - 1].y) +
                         std::abs(cells[i].z - cells[i - 1].z);
        EXPECT_EQ(step, 1);
      }
    }
    // 20000 samples are ~0.3 mm apart on a <7 m segment: a voxel the segment crosses
    // for less than that (a corner clip) may be missed by the samples, never the reverse.
    for (int i = 0; i <= 20000; ++i) {
      const Eigen::Vector3d p = a + (b - a) * (i / 20000.0);
      const Eigen::Vector3d f = (p / 0.1).array().floor();
      EXPECT_TRUE(visited.count(
          {static_cast<int>(f.x()), static_cast<int>(f.y()), static_cast<int>(f.z())}))
          << "trial " << trial << " sample " << i;
    }
  }
}

TEST(VoxelTraversal, NonFiniteSegmentVisitsNothing) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(traversed({0, 0, 0}, {nan, 0, 0}, 0.1).empty());
  EXPECT_TRUE(traversed({0, 0, 0}, {1e9, 0, 0}, 0.1).empty());
}

TEST(VisibilityMap, OneRayPassesEveryVoxelBeforeItsReturnAndHitsThatOne) {
  VisibilityParams p;
  p.ray_dedupe_m = 0.0;
  VisibilityMap map(p);
  const std::vector<Eigen::Vector3f> returns{{1.05F, 0.05F, 0.05F}};
  const VisibilityInsertStats s = map.insert_scan({0.05F, 0.05F, 0.05F}, returns);
  EXPECT_EQ(s.rays, 1U);
  EXPECT_EQ(s.voxel_visits, 11U);
  EXPECT_EQ(map.voxel_count(), 11U);
  for (int i = 0; i < 10; ++i) {
    const VoxelCounts c = map.counts({i, 0, 0});
    EXPECT_EQ(c.passes, 1);
    EXPECT_EQ(c.hits, 0);
    EXPECT_EQ(map.state(CellIndex{i, 0, 0}), SpaceState::kFree);
  }
  const VoxelCounts hit = map.counts({10, 0, 0});
  EXPECT_EQ(hit.passes, 0);
  EXPECT_EQ(hit.hits, 1);
  EXPECT_EQ(hit.hit_directions, std::uint32_t{1} << direction_bin({1.0F, 0.0F, 0.0F}));
  EXPECT_EQ(map.state(CellIndex{10, 0, 0}), SpaceState::kOccupied);
  EXPECT_EQ(map.state(CellIndex{11, 0, 0}), SpaceState::kUnseen);
  EXPECT_EQ(map.state(CellIndex{5, 1, 0}), SpaceState::kUnseen);
}

TEST(VisibilityMap, LongRaysAddFreeSpaceUpToTheMaximumRangeAndNoHit) {
  VisibilityParams p;
  p.ray_dedupe_m = 0.0;
  p.max_range_m = 1.0;
  VisibilityMap map(p);
  const std::vector<Eigen::Vector3f> returns{{5.05F, 0.05F, 0.05F}};
  const VisibilityInsertStats s = map.insert_scan({0.05F, 0.05F, 0.05F}, returns);
  EXPECT_EQ(s.clipped, 1U);
  EXPECT_EQ(map.counts({10, 0, 0}).passes, 1);
  EXPECT_EQ(map.state(CellIndex{11, 0, 0}), SpaceState::kUnseen);
  EXPECT_EQ(map.state(CellIndex{50, 0, 0}), SpaceState::kUnseen);
}

TEST(VisibilityMap, DirectionBinsCoverTheSphereAndNeighboursAreWithinTheAngle) {
  std::set<int> used;
  for (int k = 0; k < kDirectionBins; ++k) {
    EXPECT_EQ(direction_bin(direction_bin_centre(k)), k);
    EXPECT_NEAR(direction_bin_centre(k).norm(), 1.0F, 1e-5F);
  }
  // Every direction is within 30 degrees of its bin centre (Fibonacci spacing ~36 deg).
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.0F, 1.0F);
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector3f d = Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized();
    const int b = direction_bin(d);
    used.insert(b);
    EXPECT_GT(d.dot(direction_bin_centre(b)), std::cos(30.0F * std::numbers::pi_v<float> / 180));
  }
  EXPECT_EQ(used.size(), static_cast<std::size_t>(kDirectionBins));
  const Eigen::Vector3f x(1.0F, 0.0F, 0.0F);
  const std::uint32_t near = direction_bins_within(x, 0.01);
  EXPECT_EQ(near, std::uint32_t{1} << direction_bin(x));
  const std::uint32_t all = direction_bins_within(x, std::numbers::pi);
  EXPECT_EQ(all, ~std::uint32_t{0});
}

// A 4 x 3 x 2.5 m room with a 0.4 m box on the floor, scanned from two places.
struct BoxRoom {
  synthetic::Room room = synthetic::shell({4.0, 3.0, 2.5});
  Eigen::Vector3d box_lo{2.5, 1.3, 0.0};
  Eigen::Vector3d box_hi{2.9, 1.7, 0.5};
  std::vector<Eigen::Vector3d> origins{{1.0, 1.5, 1.0}, {1.2, 0.8, 1.0}};

  BoxRoom() { room.add("box", box_lo, box_hi, synthetic::solid({200, 40, 40})); }

  VisibilityMap reference_map(const VisibilityParams& p = {}) const {
    VisibilityMap map(p);
    std::uint32_t seed = 1;
    for (const Eigen::Vector3d& o : origins) {
      const PointCloud c = synthetic::scan(room, o, 1.0, 0.005, seed++);
      map.insert_scan(o.cast<float>(), c.positions);
    }
    return map;
  }
};

TEST(VisibilityMap, RoomScanSeesFreeAirOccupiedSurfacesAndNeverBehindTheBox) {
  const BoxRoom scene;
  const VisibilityMap map = scene.reference_map();
  EXPECT_EQ(map.scans(), 2U);
  // Air between the sensor and the box, the front face of the box, a wall.
  EXPECT_EQ(map.state(Eigen::Vector3f(2.0F, 1.5F, 0.6F)), SpaceState::kFree);
  EXPECT_EQ(map.state(Eigen::Vector3f(2.52F, 1.5F, 0.25F)), SpaceState::kOccupied);
  EXPECT_EQ(map.state(Eigen::Vector3f(3.98F, 1.0F, 1.5F)), SpaceState::kOccupied);
  // The floor behind the box, in its shadow from both origins (x = 3.0-3.2 at a height
  // below the line from the sensors over the box's top edge), and inside the box.
  EXPECT_EQ(map.state(Eigen::Vector3f(3.05F, 1.5F, 0.05F)), SpaceState::kUnseen);
  EXPECT_EQ(map.state(Eigen::Vector3f(2.7F, 1.5F, 0.25F)), SpaceState::kUnseen);
  // Outside the room.
  EXPECT_EQ(map.state(Eigen::Vector3f(5.0F, 1.5F, 1.0F)), SpaceState::kUnseen);
  // Line of sight: air to air is clear, through the box is not.
  EXPECT_TRUE(map.line_of_sight({1.0F, 1.5F, 1.0F}, {2.0F, 1.5F, 0.6F}, 0.0));
  EXPECT_FALSE(map.line_of_sight({1.0F, 1.5F, 0.3F}, {3.5F, 1.5F, 0.3F}, 0.2));
}

TEST(VisibilityMap, RaysThroughARemovedBoxPassItsOccupiedVoxelsFromTheSeenDirection) {
  const BoxRoom scene;
  const VisibilityMap map = scene.reference_map();
  synthetic::Room after = scene.room;
  after.remove("box");
  const Eigen::Vector3d o = scene.origins[0];
  const PointCloud current = synthetic::scan(after, o, 1.0, 0.005, 11);
  const DisappearedResult d = map.disappeared(o.cast<float>(), current.positions);
  // Voxels whose centre lies inside the box: no ray can pass them while the box is there.
  const Eigen::AlignedBox3f box(scene.box_lo.cast<float>(), scene.box_hi.cast<float>());
  const auto inside = [&](const PassedVoxel& v) { return box.contains(map.centre_of(v.voxel)); };
  std::size_t on_box = 0;
  for (const PassedVoxel& v : d.voxels) on_box += inside(v) ? 1U : 0U;
  // The reference saw the front face (x = 2.5, 4 x 5 voxels with centres inside), the top
  // (4 x 4) and the y = 1.3 side (4 x 5), 47 distinct voxels with the shared edges. From
  // the first origin, 1 degree (~3 cm at the box) reaches every front and top voxel.
  EXPECT_GE(on_box, 30U);
  // Rays also graze surfaces that are still there (a floor voxel 5-10 cm under a ray
  // ending on the floor 15 cm further on): the bare query does not know surfaces, which
  // is why core/detection confirms each pass against the NDT.
  EXPECT_GT(d.candidate_passes, d.rejected_direction);

  // The same scan with the box still there passes through no voxel inside it.
  const PointCloud unchanged = synthetic::scan(scene.room, o, 1.0, 0.005, 12);
  const DisappearedResult none = map.disappeared(o.cast<float>(), unchanged.positions);
  for (const PassedVoxel& v : none.voxels) EXPECT_FALSE(inside(v));
}

TEST(VisibilityMap, PassesFromDirectionsTheReferenceNeverSawAreRejected) {
  // The reference saw a wall voxel only along +x; a ray along -y through it is refused,
  // one along +x (within 45 degrees) is counted.
  VisibilityParams p;
  p.ray_dedupe_m = 0.0;
  VisibilityMap map(p);
  const std::vector<Eigen::Vector3f> wall{{2.05F, 0.05F, 0.05F}};
  map.insert_scan({0.05F, 0.05F, 0.05F}, wall);
  const std::vector<Eigen::Vector3f> beyond_y{{2.05F, -2.05F, 0.05F}};
  const DisappearedResult side = map.disappeared({2.05F, 2.05F, 0.05F}, beyond_y);
  EXPECT_TRUE(side.voxels.empty());
  EXPECT_EQ(side.rejected_direction, 1U);
  const std::vector<Eigen::Vector3f> beyond_x{{4.05F, 0.05F, 0.05F}};
  const DisappearedResult along = map.disappeared({0.05F, 0.05F, 0.05F}, beyond_x);
  ASSERT_EQ(along.voxels.size(), 1U);
  EXPECT_EQ(along.voxels[0].voxel, (CellIndex{20, 0, 0}));
  EXPECT_EQ(along.voxels[0].passes, 1U);
  // The caller's confirmation can refuse it.
  const DisappearedResult refused =
      map.disappeared({0.05F, 0.05F, 0.05F}, beyond_x, {}, [](const RayPass&) { return false; });
  EXPECT_TRUE(refused.voxels.empty());
  EXPECT_EQ(refused.rejected_by_caller, 1U);
}

TEST(VisibilityMap, ReturnsJustBeyondAnOccupiedVoxelDoNotPassIt) {
  VisibilityParams p;
  p.ray_dedupe_m = 0.0;
  VisibilityMap map(p);
  const std::vector<Eigen::Vector3f> wall{{2.05F, 0.05F, 0.05F}};
  map.insert_scan({0.05F, 0.05F, 0.05F}, wall);
  // 8 cm behind the voxel's far face: within end_clearance_m (0.13 m) of the return.
  const std::vector<Eigen::Vector3f> near{{2.18F, 0.05F, 0.05F}};
  EXPECT_TRUE(map.disappeared({0.05F, 0.05F, 0.05F}, near).voxels.empty());
}

TEST(VisibilityMap, DedupeKeepsEveryVoxelAndCutsTheRays) {
  const BoxRoom scene;
  VisibilityParams every;
  every.ray_dedupe_m = 0.0;
  const VisibilityMap dense = scene.reference_map(every);
  const VisibilityMap sparse = scene.reference_map();
  // 1 degree is 3.5-5 cm at 2-3 m, about one return per 5 cm cell, so dedupe merges only
  // where returns are denser (near the sensor, surfaces seen at a slant): 10% at least.
  // (A tilting laser's 0.25 deg lines are ~10x denser; docs/visibility.md measures that.)
  EXPECT_LT(sparse.rays() * 10, dense.rays() * 9);
  // Occupied voxels agree: dedupe cells (5 cm) nest in voxels (10 cm), so every voxel
  // with a return still gets a hit.
  std::size_t occupied_dense = 0;
  std::size_t occupied_sparse = 0;
  for (const auto& [v, c] : dense.voxels()) occupied_dense += c.hits > 0 ? 1U : 0U;
  for (const auto& [v, c] : sparse.voxels()) occupied_sparse += c.hits > 0 ? 1U : 0U;
  // A centroid can land in the neighbouring voxel only when its cell straddles none (5 cm
  // cells are aligned with 10 cm voxels), so the counts are equal.
  EXPECT_EQ(occupied_sparse, occupied_dense);
}

TEST(VisibilitySerialisation, RoundTripIsEqual) {
  const BoxRoom scene;
  const VisibilityMap map = scene.reference_map();
  const std::vector<std::uint8_t> bytes = map.serialise();
  const VisibilityMap back = VisibilityMap::deserialise(bytes);
  EXPECT_EQ(back.scans(), map.scans());
  EXPECT_EQ(back.rays(), map.rays());
  EXPECT_EQ(back.params().voxel_size, map.params().voxel_size);
  const auto a = map.voxels();
  const auto b = back.voxels();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_EQ(a[i].second.passes, b[i].second.passes);
    EXPECT_EQ(a[i].second.hits, b[i].second.hits);
    EXPECT_EQ(a[i].second.hit_directions, b[i].second.hit_directions);
  }
  EXPECT_EQ(back.serialise(), bytes);
  // Compact: well under 8 bytes a voxel (keys delta-coded, counts LEB128).
  EXPECT_LT(bytes.size(), 8 * a.size());
}

TEST(VisibilitySerialisation, DamagedBytesAreRefusedWithTheReason) {
  const BoxRoom scene;
  const std::vector<std::uint8_t> bytes = scene.reference_map().serialise();
  const auto kind_of = [](std::vector<std::uint8_t> b) {
    try {
      VisibilityMap::deserialise(b);
    } catch (const VisibilityFormatError& e) {
      return e.kind();
    }
    ADD_FAILURE() << "accepted";
    return VisibilityFormatError::Kind::kInvalid;
  };
  using Kind = VisibilityFormatError::Kind;
  std::vector<std::uint8_t> b = bytes;
  b[0] = 'X';
  EXPECT_EQ(kind_of(b), Kind::kBadMagic);
  b = bytes;
  b[4] = 9;
  EXPECT_EQ(kind_of(b), Kind::kUnsupportedVersion);
  b = bytes;
  b.resize(b.size() - 1);
  EXPECT_EQ(kind_of(b), Kind::kTruncated);
  EXPECT_EQ(kind_of({bytes.begin(), bytes.begin() + 10}), Kind::kTruncated);
  b = bytes;
  b[b.size() / 2] ^= 0x10;
  EXPECT_EQ(kind_of(b), Kind::kChecksumMismatch);
  b = bytes;
  b.push_back(0);
  EXPECT_EQ(kind_of(b), Kind::kInvalid);
}

TEST(VisibilityParamsValidation, NamesTheBadParameter) {
  VisibilityParams p;
  p.voxel_size = 0.0;
  EXPECT_THROW(VisibilityMap{p}, std::invalid_argument);
  p = {};
  p.ray_dedupe_m = 0.5;
  try {
    VisibilityMap m(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ray_dedupe_m"), std::string::npos);
  }
}

}  // namespace
}  // namespace patrol
