#include "core/visibility/free_space.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/cloud/voxel_filter.hpp"
#include "tests/support/synthetic_room.hpp"

namespace patrol {
namespace {

using synthetic::Room;
using synthetic::solid;

// The paper's laser as the model keeps it: 0.25 deg along a line, lines 0.53 deg apart,
// range noise 1 cm, the cloud voxelised at 2 cm (ModelSettings::scan_cloud_voxel_m).
std::vector<Eigen::Vector3f> reference_returns(const Room& room, const Eigen::Vector3d& origin,
                                               std::uint32_t seed) {
  const PointCloud raw = synthetic::scan_grid(room, origin, 0.25, 0.53, 0.01, seed, -45.0, 30.0);
  return voxel_downsample(raw, 0.02).positions;
}

// A 6 x 5 x 2.8 m room; a 2 cm board 1.6 m in front of wall y = 5 ends at x = 2.0, so
// the wall is seen past its edge.
Room room() {
  Room r = synthetic::shell({6.0, 5.0, 2.8});
  r.add("partition", {0.5, 3.4, 0.0}, {2.0, 3.42, 2.0}, solid({120, 160, 120}));
  return r;
}

const Eigen::Vector3d kSensorA(3.0, 2.0, 1.0);
const Eigen::Vector3d kSensorB(3.6, 2.3, 1.0);

const FreeSpace& two_scans() {
  static const FreeSpace fs = [] {
    FreeSpace f;
    f.insert_scan(kSensorA.cast<float>(), reference_returns(room(), kSensorA, 1));
    f.insert_scan(kSensorB.cast<float>(), reference_returns(room(), kSensorB, 2));
    return f;
  }();
  return fs;
}

// Points on a grid of the plane `coordinate` = `at` (0: x, 1: y, 2: z), the other two
// coordinates over [lo, hi] in 2 cm steps.
std::vector<Eigen::Vector3f> grid(int coordinate, double at, const Eigen::Vector2d& lo,
                                  const Eigen::Vector2d& hi) {
  std::vector<Eigen::Vector3f> out;
  const int a = coordinate == 0 ? 1 : 0;
  const int b = coordinate == 2 ? 1 : 2;
  for (double u = lo[0]; u <= hi[0] + 1e-9; u += 0.02) {
    for (double v = lo[1]; v <= hi[1] + 1e-9; v += 0.02) {
      Eigen::Vector3f p;
      p[coordinate] = static_cast<float>(at);
      p[a] = static_cast<float>(u);
      p[b] = static_cast<float>(v);
      out.push_back(p);
    }
  }
  return out;
}

std::size_t with_evidence(const FreeSpace& fs, const std::vector<Eigen::Vector3f>& points) {
  return static_cast<std::size_t>(std::count_if(
      points.begin(), points.end(), [&](const auto& p) { return fs.excess(p) > 0.0F; }));
}

TEST(FreeSpace, ABoardInFrontOfASeenWallIsInFreeSpace) {
  // A door 6.5 cm in front of wall y = 5 (paper_lab's sliding door), x 2.6..3.4 facing
  // both sensors from ~3 m.
  const std::vector<Eigen::Vector3f> board = grid(1, 4.935, {2.6, 0.4}, {3.4, 1.6});
  std::vector<float> excess;
  for (const Eigen::Vector3f& p : board) excess.push_back(two_scans().excess(p));
  std::sort(excess.begin(), excess.end());
  // 6.5 cm less the 2 cm margin, the second nearest wall return of the neighbourhood
  // (noise) and the wall's slope across it.
  const float median = excess[excess.size() / 2];
  EXPECT_GT(median, 0.008F);
  EXPECT_LT(median, 0.03F);
  EXPECT_GE(with_evidence(two_scans(), board), board.size() * 9 / 10);
  // Far in front of it, the full distance less the margin.
  EXPECT_NEAR(two_scans().excess({3.0F, 4.0F, 1.0F}), 1.0F - 0.02F, 0.04F);
}

TEST(FreeSpace, NothingOnOrBehindTheWallOrWithinTheMargin) {
  EXPECT_EQ(with_evidence(two_scans(), grid(1, 5.0, {2.6, 0.4}, {3.4, 1.6})), 0U);
  EXPECT_EQ(with_evidence(two_scans(), grid(1, 4.975, {2.6, 0.4}, {3.4, 1.6})), 0U);  // 2.5 cm
  EXPECT_EQ(with_evidence(two_scans(), grid(1, 5.05, {2.6, 0.4}, {3.4, 1.6})), 0U);   // behind
  // Behind the partition, where the sensors never looked.
  EXPECT_EQ(with_evidence(two_scans(), grid(1, 3.6, {0.8, 0.4}, {1.5, 1.6})), 0U);
}

TEST(FreeSpace, TheNearerSurfaceWinsAtADepthEdge) {
  // The partition's face (y 3.4) up to its edge at x = 2.0, the wall 1.6 m behind it.
  EXPECT_EQ(with_evidence(two_scans(), grid(1, 3.4, {1.6, 0.4}, {2.0, 1.6})), 0U);
  // 2 cm past the edge in its plane, where each sensor's own ray to the point went on to
  // the wall, but within the query's reach (~1 deg, 3 cm at 1.7 m): still none.
  EXPECT_EQ(with_evidence(two_scans(), grid(0, 2.02, {3.40, 0.4}, {3.42, 1.6})), 0U);
  // 20 cm past the edge the sensors saw the wall behind: free.
  const std::vector<Eigen::Vector3f> past = grid(0, 2.2, {3.40, 0.4}, {3.42, 1.6});
  EXPECT_EQ(with_evidence(two_scans(), past), past.size());
}

TEST(FreeSpace, AFloorSeenAtAGrazingAngleIsNotFree) {
  // The floor 2-2.9 m from the sensors (horizontally), seen 19-27 deg below the
  // horizontal, and 1 cm above it (within the noise).
  EXPECT_EQ(with_evidence(two_scans(), grid(2, 0.0, {2.4, 4.0}, {4.0, 4.9})), 0U);
  EXPECT_EQ(with_evidence(two_scans(), grid(2, 0.01, {2.4, 4.0}, {4.0, 4.9})), 0U);
  // 10 cm above it is free.
  const std::vector<Eigen::Vector3f> above = grid(2, 0.1, {2.6, 4.0}, {3.4, 4.4});
  EXPECT_EQ(with_evidence(two_scans(), above), above.size());
}

TEST(FreeSpace, OneScanCannotMakeEvidence) {
  FreeSpace one;
  one.insert_scan(kSensorA.cast<float>(), reference_returns(room(), kSensorA, 1));
  const Eigen::Vector3f p(3.0F, 4.0F, 1.0F);
  EXPECT_EQ(one.excess(p), 0.0F);
  FreeSpaceParams single;
  single.min_scans = 1;
  FreeSpace lone(single);
  lone.insert_scan(kSensorA.cast<float>(), reference_returns(room(), kSensorA, 1));
  EXPECT_GT(lone.excess(p), 0.9F);
  // A 0.25 deg image over the tilt range: 1440 columns x ~300 rows of 2 bytes.
  EXPECT_GT(lone.memory_bytes(), 1440U * 290U * 2U);
  EXPECT_LT(lone.memory_bytes(), 1440U * 310U * 2U + 1024U);
}

TEST(FreeSpace, RejectsParametersThatMakeNoSense) {
  // Each refusal names the parameter, so it is refused for its own reason.
  const auto refused_for = [](const FreeSpaceParams& p) -> std::string {
    try {
      FreeSpace f(p);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "accepted";
  };
  FreeSpaceParams p;
  p.min_scans = 0;
  EXPECT_NE(refused_for(p).find("min_scans"), std::string::npos) << refused_for(p);
  p = {};
  p.pixel_deg = 0.0;
  EXPECT_NE(refused_for(p).find("pixel_deg"), std::string::npos) << refused_for(p);
  p = {};
  p.margin_m = -0.01;
  EXPECT_NE(refused_for(p).find("margin_m"), std::string::npos) << refused_for(p);
  EXPECT_EQ(refused_for(FreeSpaceParams{}), "accepted");
}

}  // namespace
}  // namespace patrol
