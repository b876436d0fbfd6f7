#include "core/detection/change_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <tuple>

#include "core/detection/cell_clusters.hpp"
#include "tests/unit/core/detection/detection_scene.hpp"

namespace patrol {
namespace {

using namespace detection_test;

bool near_box(const Eigen::Vector3f& p, const Eigen::AlignedBox3d& box, double margin) {
  return box.exteriorDistance(p.cast<double>()) <= margin;
}

std::vector<const ChangeRegion*> regions_near(const ScanDetection& d,
                                              const Eigen::AlignedBox3d& box, double margin) {
  std::vector<const ChangeRegion*> out;
  for (const ChangeRegion& r : d.regions) {
    if (near_box(r.centroid, box, margin)) out.push_back(&r);
  }
  return out;
}

std::size_t count_label(const ScanDetection& d, std::span<const std::size_t> idx, PointLabel l) {
  return static_cast<std::size_t>(
      std::count_if(idx.begin(), idx.end(), [&](std::size_t i) { return d.labels[i] == l; }));
}

TEST(ChangeDetector, UnchangedRoomFromANewPoseHasNoRegions) {
  const Scan s = make_scan(reference_room(), kPoseC, "C", 9);
  const ScanDetection d = detector().detect(s, kPoseC.T_model_robot());
  EXPECT_TRUE(d.regions.empty()) << d.regions.size() << " regions, first "
                                 << to_string(d.regions.front().kind) << " at "
                                 << d.regions.front().centroid.transpose();
  // Points flagged at all: a fraction of a percent (noise at cell edges, sparse cells).
  const std::size_t flagged = d.stats.labels[static_cast<std::size_t>(PointLabel::kAppeared)] +
                              d.stats.labels[static_cast<std::size_t>(PointLabel::kColour)];
  EXPECT_LT(static_cast<double>(flagged), 0.005 * static_cast<double>(d.stats.points));
  // A few isolated voxels at edges pass the confirmation; the region minimum (3 connected
  // cells) absorbs them.
  EXPECT_LT(d.disappeared_voxels.size(), 10U);
}

TEST(ChangeDetector, AddedBoxAppears) {
  const Patrol& p = patrol();
  for (const ScanDetection* d : {&p.da, &p.db}) {
    const Scan& scan = d == &p.da ? p.a : p.b;
    const auto idx = points_of(scan, p.room, "added_box");
    ASSERT_GT(idx.size(), 100U);
    // Every box point is flagged: appeared, except its foot (the bottom 6 cm of 50: the
    // registration tolerance plus the NDT's noise allowance above the floor), which is
    // flagged by its colour.
    const std::size_t appeared = count_label(*d, idx, PointLabel::kAppeared);
    EXPECT_EQ(appeared + count_label(*d, idx, PointLabel::kColour), idx.size());
    EXPECT_GT(appeared, idx.size() * 8 / 10);
    const auto found = regions_near(*d, kAddedBox, 0.05);
    ASSERT_EQ(found.size(), 1U) << d->scan_id;
    const ChangeRegion& r = *found.front();
    EXPECT_EQ(r.kind, RegionKind::kAppeared);
    EXPECT_EQ(r.point_count, idx.size());
    // The box is 0.4 x 0.3 x 0.5 m; a view sees two or three faces, whose oriented box
    // spans the full diagonal extent at most (0.71 m) and the height at least.
    EXPECT_GT(r.box.size().maxCoeff(), 0.45F);
    EXPECT_LT(r.box.size().maxCoeff(), 0.75F);
    EXPECT_NEAR(r.max_score, 1.0F, 1e-6F);
    EXPECT_EQ(r.seen_by, std::vector<std::string>{d->scan_id});
  }
}

TEST(ChangeDetector, RemovedBoxDisappears) {
  const Patrol& p = patrol();
  for (const ScanDetection* d : {&p.da, &p.db}) {
    const auto found = regions_near(*d, kRemovedBox, 0.1);
    ASSERT_FALSE(found.empty()) << d->scan_id;
    std::size_t disappeared = 0;
    for (const ChangeRegion* r : found) {
      // Nothing appeared there: the floor under the box was never seen (unknown).
      EXPECT_EQ(r->kind, RegionKind::kDisappeared) << d->scan_id;
      disappeared += r->kind == RegionKind::kDisappeared ? 1U : 0U;
      // The crossings lie on the old box's faces.
      for (const Eigen::Vector3f& q : r->points) EXPECT_TRUE(near_box(q, kRemovedBox, 0.1));
    }
    EXPECT_EQ(disappeared, 1U) << d->scan_id;
    // The only disappeared region anywhere.
    std::size_t all = 0;
    for (const ChangeRegion& r : d->regions) all += r.kind == RegionKind::kDisappeared ? 1U : 0U;
    EXPECT_EQ(all, 1U) << d->scan_id;
  }
}

// The points of `d` inside the recoloured patch by 3 cm (colour bleeds across its edge
// within a cell).
std::vector<std::size_t> patch_interior(const ScanDetection& d) {
  std::vector<std::size_t> patch;
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    const Eigen::Vector3d q = d.cloud.positions[i].cast<double>();
    if (kPatch.exteriorDistance(q) == 0.0 && q.y() > kPatch.min().y() + 0.03 &&
        q.y() < kPatch.max().y() - 0.03 && q.z() > kPatch.min().z() + 0.03 &&
        q.z() < kPatch.max().z() - 0.03) {
      patch.push_back(i);
    }
  }
  return patch;
}

TEST(ChangeDetector, RecolouredPatchIsColour) {
  const Patrol& p = patrol();
  const ScanDetection& d = p.da;
  const std::vector<std::size_t> patch = patch_interior(d);
  ASSERT_GT(patch.size(), 200U);
  EXPECT_GE(count_label(d, patch, PointLabel::kColour), patch.size() * 95 / 100);
  EXPECT_EQ(count_label(d, patch, PointLabel::kAppeared), 0U);
  const auto found = regions_near(d, kPatch, 0.05);
  ASSERT_EQ(found.size(), 1U);
  EXPECT_EQ(found.front()->kind, RegionKind::kColour);
  // 1.0 x 0.8 m, flat against the wall.
  EXPECT_NEAR(found.front()->box.size()[0], 1.0F, 0.1F);
  EXPECT_NEAR(found.front()->box.size()[1], 0.8F, 0.1F);
  EXPECT_LT(found.front()->box.size()[2], 0.05F);
}

TEST(ChangeDetector, NeverObservedSpaceIsUnknownAndNeverARegion) {
  const Patrol& p = patrol();
  const ScanDetection& d = p.da;
  const auto idx = points_of(p.a, p.room, "niche_thing");
  ASSERT_GT(idx.size(), 50U);
  EXPECT_EQ(count_label(d, idx, PointLabel::kUnknown), idx.size());
  const Eigen::AlignedBox3d niche(Eigen::Vector3d(4.7, 0.0, 0.0), Eigen::Vector3d(6.0, 1.2, 2.8));
  for (const ChangeRegion& r : d.regions) {
    EXPECT_FALSE(near_box(r.centroid, niche, 0.0))
        << to_string(r.kind) << " at " << r.centroid.transpose();
  }
  // Without visibility (the paper), the same object is a change.
  DetectionParams paper;
  paper.use_visibility = false;
  const ScanDetection blind = detector(paper, false).detect(p.a, kPoseA.T_model_robot());
  EXPECT_EQ(count_label(blind, idx, PointLabel::kAppeared), idx.size());
  const Eigen::Vector3f thing = kNicheThing.center().cast<float>();
  EXPECT_TRUE(std::any_of(blind.regions.begin(), blind.regions.end(),
                          [&](const ChangeRegion& r) { return r.box.contains(thing, 0.05F); }));
}

TEST(ChangeDetector, RegistrationErrorWithinTheToleranceRaisesNothing) {
  const Scan s = make_scan(reference_room(), kPoseC, "C", 9);
  // 3 cm and 0.25 deg off: up to 5 cm on the far walls, beyond the NDT query's own 2 cm
  // support tolerance (2 noise sigmas), within it plus registration_tolerance_m.
  const Transform wrong =
      kPoseC.T_model_robot() * Transform(Eigen::Translation3d(0.021, -0.021, 0.0)) *
      Transform(Eigen::AngleAxisd(0.25 * std::numbers::pi / 180.0, Eigen::Vector3d::UnitZ()));
  const ScanDetection d = detector().detect(s, wrong);
  EXPECT_TRUE(d.regions.empty()) << d.regions.size();
  // The paper's test alone (no tolerance) flags surfaces.
  DetectionParams strict;
  strict.registration_tolerance_m = 0.0;
  const ScanDetection s0 = detector(strict).detect(s, wrong);
  EXPECT_LT(d.stats.labels[static_cast<std::size_t>(PointLabel::kAppeared)], 10U);
  EXPECT_FALSE(s0.regions.empty());
}

// A board 6.5 cm in front of wall y = 5 (paper_lab's sliding door), seen by patrol pose B.
const Eigen::AlignedBox3d kDoor(Eigen::Vector3d(2.6, 4.935, 0.5), Eigen::Vector3d(3.4, 4.955, 1.3));

TEST(FreeSpaceScore, ABoardTheToleranceHidesIsInSpaceTheReferenceSawFree) {
  Room room = reference_room();
  room.add("door", kDoor.min(), kDoor.max(), solid({200, 170, 190}));
  const Scan s = make_scan(room, kPoseB, "B", 8);
  const auto door = points_of(s, room, "door");
  ASSERT_GT(door.size(), 100U);
  // A robot registering worse (6 cm of tolerance): the door is within it of the wall.
  DetectionParams p;
  p.registration_tolerance_m = 0.06;
  const ChangeDetector without(reference().ndt, &reference().visibility, {}, p);
  const ScanDetection d0 = without.detect(s, kPoseB.T_model_robot());
  EXPECT_GT(count_label(d0, door, PointLabel::kUnchanged), door.size() * 9 / 10);
  EXPECT_TRUE(regions_near(d0, kDoor, 0.1).empty());

  p.free_space_appears = true;
  const ChangeDetector with(reference().ndt, &reference().visibility, {}, p, nullptr,
                            &reference().free_space);
  const ScanDetection d = with.detect(s, kPoseB.T_model_robot());
  // 6.5 cm less the 2 cm margin, the nearest wall return's noise and the wall's slope
  // across the query's reach: >= 2.1 noise sigmas, a score >= 0.99.
  EXPECT_GT(count_label(d, door, PointLabel::kAppeared), door.size() * 8 / 10);
  std::size_t high = 0;
  for (std::size_t i : door) {
    EXPECT_GE(d.scores.spatial[i], d.free_space[i]);
    EXPECT_GE(d.scores.spatial[i], d0.scores.spatial[i]);
    high += d.free_space[i] >= 0.99F ? 1U : 0U;
  }
  EXPECT_GT(high, door.size() * 8 / 10);
  ASSERT_EQ(regions_near(d, kDoor, 0.1).size(), 1U);
  EXPECT_EQ(regions_near(d, kDoor, 0.1).front()->kind, RegionKind::kAppeared);
  EXPECT_GE(d.stats.free_space_points, high);  // and a few elsewhere
}

TEST(FreeSpaceScore, TheUnchangedRoomHasNoFreeSpaceEvidence) {
  const Scan s = make_scan(reference_room(), kPoseC, "C", 9);
  DetectionParams p;
  p.free_space_appears = true;
  const ChangeDetector with(reference().ndt, &reference().visibility, {}, p, nullptr,
                            &reference().free_space);
  const ScanDetection d = with.detect(s, kPoseC.T_model_robot());
  EXPECT_GT(d.stats.free_space_queries, d.stats.points * 9 / 10);  // no samples: all asked
  EXPECT_LT(d.stats.free_space_points, d.stats.points / 1000);
  EXPECT_TRUE(d.regions.empty()) << d.regions.size();
}

TEST(ChangeDetector, LabelsAndScoresFillTheDifferenceCloudFields) {
  const ScanDetection& d = patrol().da;
  ASSERT_EQ(d.labels.size(), d.cloud.size());
  const ScalarField* label = d.cloud.field(kLabelField);
  const ScalarField* spatial = d.cloud.field(kSpatialScoreField);
  const ScalarField* colour = d.cloud.field(kColourScoreField);
  ASSERT_NE(label, nullptr);
  ASSERT_NE(spatial, nullptr);
  ASSERT_NE(colour, nullptr);
  std::array<std::size_t, kPointLabelCount> counts{};
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    EXPECT_EQ(label->values[i], static_cast<float>(d.labels[i]));
    ++counts[static_cast<std::size_t>(d.labels[i])];
    if (d.labels[i] == PointLabel::kAppeared) {
      EXPECT_GE(spatial->values[i], 0.99F);
    }
  }
  EXPECT_EQ(counts, d.stats.labels);
  // The scan's own field stays.
  EXPECT_NE(d.cloud.field("solid"), nullptr);
  // Points seen through the removed box are labelled disappeared.
  EXPECT_GT(d.stats.labels[static_cast<std::size_t>(PointLabel::kDisappeared)], 20U);
  EXPECT_EQ(d.disappeared_points.size(), d.disappeared_points.field(kLabelField)->values.size());
}

TEST(ChangeDetector, EvidenceCropsShowTheRegionNowAndBefore) {
  const Patrol& p = patrol();
  const auto found = regions_near(p.da, kAddedBox, 0.05);
  ASSERT_EQ(found.size(), 1U);
  const ChangeRegion& r = *found.front();
  ASSERT_FALSE(r.current_crop.empty());
  EXPECT_EQ(r.current_crop.scan_id, "A");
  // The yellow box (220, 200, 40) now: the crop is the projected oriented box of the
  // visible faces (wider than their silhouette) plus 25% per side, so the box fills a
  // sixth of it or more ...
  const auto yellow_share = [](const cv::Mat& bgr) {
    int n = 0;
    for (int v = 0; v < bgr.rows; ++v) {
      for (int u = 0; u < bgr.cols; ++u) {
        const cv::Vec3b& c = bgr.at<cv::Vec3b>(v, u);
        n += (c[2] > 180 && c[1] > 160 && c[0] < 80) ? 1 : 0;
      }
    }
    return static_cast<double>(n) / (bgr.rows * bgr.cols);
  };
  EXPECT_GT(yellow_share(r.current_crop.bgr), 0.12);
  // ... and none of it in the reference, taken from the most similar direction: the
  // reference pose whose line of sight to the box is nearest A's.
  ASSERT_FALSE(r.reference_crop.empty());
  EXPECT_EQ(yellow_share(r.reference_crop.bgr), 0.0);
  const Eigen::Vector3d c = r.centroid.cast<double>();
  const Eigen::Vector3d now = c - kPoseA.sensor();
  double best = 1e9;
  std::string best_id;
  for (std::size_t i = 0; i < reference_poses().size(); ++i) {
    const Eigen::Vector3d then = c - reference_poses()[i].sensor();
    const double angle = std::acos(now.normalized().dot(then.normalized()));
    if (angle < best) {
      best = angle;
      best_id = "ref" + std::to_string(i);
    }
  }
  EXPECT_EQ(r.reference_crop.scan_id, best_id);
  EXPECT_GE(r.current_crop.rect.width, DetectionParams{}.min_crop_px);
}

TEST(OrientedBox, PrincipalAxesAndExtentsOfARotatedCuboid) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0F, 1.0F);
  const Eigen::Matrix3f R =
      Eigen::AngleAxisf(0.5F, Eigen::Vector3f(1.0F, 2.0F, 3.0F).normalized()).toRotationMatrix();
  const Eigen::Vector3f half(0.6F, 0.3F, 0.1F);
  const Eigen::Vector3f centre(1.0F, 2.0F, 3.0F);
  std::vector<Eigen::Vector3f> pts;
  pts.reserve(20000);
  for (int i = 0; i < 20000; ++i) {
    pts.push_back(centre + R * Eigen::Vector3f(u(rng), u(rng), u(rng)).cwiseProduct(half));
  }
  const OrientedBox b = oriented_box(pts);
  // 20000 uniform points reach within ~1e-4 of each face; PCA axes of a 6:3:1 box are
  // determined to ~1e-2 rad by that many samples.
  EXPECT_NEAR(b.half_extents.x(), 0.6F, 0.01F);
  EXPECT_NEAR(b.half_extents.y(), 0.3F, 0.01F);
  EXPECT_NEAR(b.half_extents.z(), 0.1F, 0.01F);
  EXPECT_LT((b.centre - centre).norm(), 0.01F);
  for (int k = 0; k < 3; ++k) EXPECT_GT(std::abs(b.axes.col(k).dot(R.col(k))), 0.999F);
  EXPECT_NEAR(b.axes.determinant(), 1.0F, 1e-5F);
  for (const Eigen::Vector3f& p : pts) EXPECT_TRUE(b.contains(p, 1e-5F));
  EXPECT_EQ(oriented_box({}).half_extents, Eigen::Vector3f::Zero());
}

TEST(ConnectedCells, TwentySixNeighboursJoinAndGapsSeparate) {
  const std::vector<CellIndex> cells{{0, 0, 0}, {1, 1, 1}, {5, 0, 0}, {2, 2, 2},
                                     {7, 0, 0}, {6, 0, 0}, {3, 3, 4}};
  std::size_t n = 0;
  const std::vector<std::uint32_t> c = connected_cells(cells, n);
  EXPECT_EQ(n, 3U);
  EXPECT_EQ(c, (std::vector<std::uint32_t>{0, 0, 1, 0, 1, 1, 2}));
}

TEST(DetectionParamsValidation, NamesTheBadParameter) {
  DetectionParams p;
  p.spatial_threshold = 1.0F;
  try {
    detector(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("spatial_threshold"), std::string::npos);
  }
}

// ---------------------------------------------------------------- pass confirmation

namespace overhang_test {

// A vertical board in the plane x = 2.23 (inside one 0.5 m NDT cell and one 0.1 m voxel
// along x), z 0.05..0.45, y 0..kEdge, sampled on a 1 cm grid and, as a laser at a
// slant samples the ends of a board, twenty times as densely in 5 cm strips at both
// ends: its Gaussian's deviation along y is then larger than a uniform board's and
// its support (sqrt(3) sigma) reaches past the real edge.
constexpr float kBoardX = 2.23F;
constexpr float kEdge = 0.33F;  // inside the voxel y 0.3..0.4
const Eigen::Vector3f kRefOrigin(0.0F, 0.15F, 0.25F);

std::vector<Eigen::Vector3f> board() {
  std::vector<Eigen::Vector3f> p;
  for (int iy = 0; iy <= 33; ++iy) {
    for (int iz = 5; iz <= 45; ++iz) {
      const float y = 0.01F * static_cast<float>(iy);
      const int copies = (y < 0.05F || y > kEdge - 0.05F) ? 20 : 1;
      for (int k = 0; k < copies; ++k) {
        // Spread the copies over the 1 cm square so the covariance stays well posed.
        const float dy = 0.0005F * static_cast<float>(k % 5);
        const float dz = 0.0005F * static_cast<float>(k / 5);
        p.emplace_back(kBoardX, std::min(y + dy, kEdge), 0.01F * static_cast<float>(iz) + dz);
      }
    }
  }
  return p;
}

struct Fixture {
  ColourNdt ndt;
  VisibilityMap visibility;
  SurfaceSamples samples;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x{ColourNdt(), VisibilityMap(), SurfaceSamples()};
    PointCloud cloud;
    for (const Eigen::Vector3f& p : board()) cloud.push_back(p, Rgb{128, 128, 128});
    x.ndt = build_colour_ndt(cloud).model;
    x.visibility.insert_scan(kRefOrigin, cloud.positions);
    x.samples.insert(cloud.positions);
    return x;
  }();
  return f;
}

// A patrol scan from (0, y0, 0.25) whose returns lie on a wall at x = 3.2 around
// (y0 +- 3 cm, z 0.15..0.35): the rays cross the board's plane near y0.
Scan scan_through(float y0) {
  Scan s;
  s.id = "through";
  s.sensor_origin = Eigen::Vector3d(0.0, y0, 0.25);
  for (int iy = -3; iy <= 3; ++iy) {
    for (int iz = 15; iz <= 35; ++iz) {
      s.points.push_back(
          {3.2F, y0 + 0.01F * static_cast<float>(iy) * 1.5F, 0.01F * static_cast<float>(iz)},
          Rgb{128, 128, 128});
    }
  }
  return s;
}

}  // namespace overhang_test

TEST(PassConfirmation, ARayPastAnOverhangingGaussianIsNotDisappeared) {
  using namespace overhang_test;
  const Fixture& f = fixture();
  // The premise: one Gaussian, whose support along y reaches past the edge by more
  // than the 3 cm at which the rays pass it.
  ASSERT_EQ(f.ndt.gaussians().size(), 1U);
  const NdtGaussian& g = f.ndt.gaussians()[0];
  const float reach = g.mean.y() + std::sqrt(3.0F * g.covariance(1, 1));
  ASSERT_GT(reach, kEdge + 0.05F) << "the board's Gaussian does not overhang its edge";

  DetectionParams gaussian_only;
  gaussian_only.pass_interior_margin_m = -1.0;
  const ChangeDetector by_ndt(f.ndt, &f.visibility, {}, gaussian_only, &f.samples);
  const ChangeDetector by_samples(f.ndt, &f.visibility, {}, DetectionParams{}, &f.samples);

  // 3 cm past the real edge: inside the Gaussian's patch, outside the board.
  const Scan past = scan_through(kEdge + 0.03F);
  const ScanDetection a = by_ndt.detect(past, Transform::Identity());
  ASSERT_GT(a.stats.disappeared_voxels, 0U) << "the Gaussian test alone should be fooled";
  const ScanDetection b = by_samples.detect(past, Transform::Identity());
  EXPECT_EQ(b.stats.disappeared_voxels, 0U);
  EXPECT_GT(b.stats.rejected_by_samples, 0U);
  EXPECT_TRUE(b.disappeared_points.empty());
}

TEST(PassConfirmation, ARayThroughTheMiddleOfAVanishedBoardIsDisappeared) {
  using namespace overhang_test;
  const Fixture& f = fixture();
  const ChangeDetector detector(f.ndt, &f.visibility, {}, DetectionParams{}, &f.samples);
  // The board is gone: rays from its reference side now reach the wall behind it.
  const ScanDetection d = detector.detect(scan_through(0.16F), Transform::Identity());
  EXPECT_GT(d.stats.disappeared_voxels, 0U);
  EXPECT_EQ(d.stats.rejected_by_samples, 0U);
  ASSERT_FALSE(d.disappeared_points.empty());
  for (const Eigen::Vector3f& x : d.disappeared_points.positions) {
    EXPECT_NEAR(x.x(), kBoardX, 0.02F);  // crossings on the board's plane (its noise floor)
  }
}

TEST(PassConfirmation, AGaussianOfTooFewReturnsConfirmsNoPass) {
  using namespace overhang_test;
  const Fixture& f = fixture();
  ASSERT_EQ(f.ndt.gaussians().size(), 1U);
  const std::uint32_t n = f.ndt.gaussians()[0].point_count;
  DetectionParams enough;
  enough.pass_min_gaussian_points = n;
  DetectionParams too_few = enough;
  too_few.pass_min_gaussian_points = n + 1;
  const Scan gone = scan_through(0.16F);
  const ScanDetection a = ChangeDetector(f.ndt, &f.visibility, {}, enough, &f.samples)
                              .detect(gone, Transform::Identity());
  const ScanDetection b = ChangeDetector(f.ndt, &f.visibility, {}, too_few, &f.samples)
                              .detect(gone, Transform::Identity());
  EXPECT_GT(a.stats.disappeared_voxels, 0U);
  EXPECT_GT(b.stats.candidate_passes, 0U);
  EXPECT_EQ(b.stats.passed_voxels, 0U);
  EXPECT_EQ(b.stats.disappeared_voxels, 0U);
  EXPECT_TRUE(b.disappeared_points.empty());
}

namespace overhang_test {

// A patrol scan from (0, 0.16, 0.25) with `ny` x `nz` rays on a 5 cm grid ending on the
// wall at x = 3.2 around (0.16, 0.2625), one per 5 cm ray cell of the visibility map
// (VisibilityParams::ray_dedupe_m, away from the cell borders): each crosses the vanished
// board once, 3.5 cm apart (2.23 / 3.2 of the grid), at least 5 mm from a voxel border.
Scan rays_through(int ny, int nz) {
  Scan s;
  s.id = "grid";
  s.sensor_origin = Eigen::Vector3d(0.0, 0.16, 0.25);
  for (int iy = 0; iy < ny; ++iy) {
    for (int iz = 0; iz < nz; ++iz) {
      const float y = 0.16F + 0.05F * (static_cast<float>(iy) - 0.5F * static_cast<float>(ny - 1));
      const float z =
          0.2625F + 0.05F * (static_cast<float>(iz) - 0.5F * static_cast<float>(nz - 1));
      s.points.push_back({3.2F, y, z}, Rgb{128, 128, 128});
    }
  }
  return s;
}

}  // namespace overhang_test

TEST(RegionMinimum, AVanishedPatchNeedsAsManyCrossingsAsAnAppearedOne) {
  using namespace overhang_test;
  const Fixture& f = fixture();
  const DetectionParams params;
  ASSERT_EQ(params.min_region_points, 25U) << "the sizes below are built around 25";
  const ChangeDetector detector(f.ndt, &f.visibility, {}, params, &f.samples);
  // 5 x 5 rays: 25 crossings over 14 x 14 cm, above the extent minima (5 and 3 cm):
  // exactly the minimum, one region of every crossing.
  const ScanDetection at = detector.detect(rays_through(5, 5), Transform::Identity());
  ASSERT_EQ(at.disappeared_points.size(), 25U);
  ASSERT_EQ(at.regions.size(), 1U);
  EXPECT_EQ(at.regions[0].kind, RegionKind::kDisappeared);
  EXPECT_EQ(at.regions[0].point_count, 25U);
  // The premise: the extents pass (14 cm across the grid, whichever in-plane axes the
  // isotropic square gives the box).
  EXPECT_GE(at.regions[0].box.size()[1], 0.13F);
  // 4 x 6 rays: 24 crossings over 10 x 17 cm, wide enough, one short: no region.
  const ScanDetection under = detector.detect(rays_through(4, 6), Transform::Identity());
  ASSERT_EQ(under.disappeared_points.size(), 24U);
  EXPECT_TRUE(under.regions.empty());
  EXPECT_EQ(under.stats.regions_dropped, 1U);
}

// ---------------------------------------------------------------- white balance

namespace {

// The patrol light of the simulator: darker and tinted.
Scan tinted(Scan s, const Eigen::Vector3f& tint) {
  for (Rgb& c : s.points.colours) {
    const auto f = [](std::uint8_t v, float k) {
      return static_cast<std::uint8_t>(std::clamp(std::lround(v * k), 0L, 255L));
    };
    c = {f(c.r, tint[0]), f(c.g, tint[1]), f(c.b, tint[2])};
  }
  return s;
}

std::size_t count_all(const ScanDetection& d, PointLabel l) {
  return d.stats.labels[static_cast<std::size_t>(l)];
}

}  // namespace

TEST(WhiteBalance, ATintedScanOfTheUnchangedRoomIsBalancedBack) {
  const Eigen::Vector3f tint = Eigen::Vector3f(1.1F, 1.0F, 0.8F) * 0.72F;
  const Scan s = tinted(make_scan(reference_room(), kPoseC, "C", 9), tint);
  DetectionParams off;
  off.white_balance = false;
  const ScanDetection raw = detector(off).detect(s, kPoseC.T_model_robot());
  const ScanDetection wb = detector().detect(s, kPoseC.T_model_robot());
  // Chromaticity keeps the tint over the luma of a grey surface:
  // Y(tint) / 0.72 = 0.299 * 1.1 + 0.587 + 0.114 * 0.8 = 1.0071.
  const Eigen::Vector3f expected = Eigen::Vector3f(1.1F, 1.0F, 0.8F) / 1.0071F;
  // The room's surfaces are coloured, not grey, and 8-bit rounding: 2% of the factor.
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(wb.stats.white_balance[k], expected[k], 0.02F) << k;
  EXPECT_GT(wb.stats.white_balance_samples, 1000U);
  // Without the correction the tint is a colour change nearly everywhere; with it, on
  // almost no point (edges where a cell's colours mix).
  const std::size_t n = s.points.size();
  EXPECT_GT(count_all(raw, PointLabel::kColour), n / 4);
  EXPECT_LT(count_all(wb, PointLabel::kColour), n / 100);
  EXPECT_TRUE(std::none_of(wb.regions.begin(), wb.regions.end(),
                           [](const ChangeRegion& r) { return r.kind == RegionKind::kColour; }));
}

TEST(WhiteBalance, TooFewPairedSamplesLeaveTheColoursAlone) {
  const Eigen::Vector3f tint = Eigen::Vector3f(1.1F, 1.0F, 0.8F) * 0.72F;
  const Scan s = tinted(make_scan(reference_room(), kPoseC, "C", 9), tint);
  // More samples asked for than the scan has points: no estimate, factors exactly 1.
  DetectionParams params;
  params.white_balance_min_samples = s.points.size() + 1;
  const ScanDetection d = detector(params).detect(s, kPoseC.T_model_robot());
  EXPECT_EQ(d.stats.white_balance_samples, 0U);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(d.stats.white_balance[k], 1.0F) << k;
}

TEST(WhiteBalance, ARealColourChangeSurvivesTheBalance) {
  const Patrol& p = patrol();
  const Eigen::Vector3f tint = Eigen::Vector3f(1.1F, 1.0F, 0.8F) * 0.72F;
  const ScanDetection d = detector().detect(tinted(p.a, tint), kPoseA.T_model_robot());
  // The red patch is a few percent of the scan: the median does not follow it.
  const Eigen::Vector3f expected = Eigen::Vector3f(1.1F, 1.0F, 0.8F) / 1.0071F;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(d.stats.white_balance[k], expected[k], 0.02F) << k;
  const std::vector<std::size_t> patch = patch_interior(d);
  ASSERT_GT(patch.size(), 200U);
  // As in RecolouredPatchIsColour, under the untinted light.
  EXPECT_GE(count_label(d, patch, PointLabel::kColour), patch.size() * 95 / 100);
  const auto found = regions_near(d, kPatch, 0.05);
  ASSERT_EQ(found.size(), 1U);
  EXPECT_EQ(found.front()->kind, RegionKind::kColour);
}

// ---------------------------------------------------------------- vanished colours

namespace poster_test {

// A cream wall at x = 4 with a 0.6 x 0.85 m poster 6 mm in front of it: navy in the
// reference with cream lines of text (2 cm every 10 cm), all cream in the patrol (a new
// poster of the same size, in the wall's colour).
constexpr Rgb kCream{214, 206, 188};
constexpr Rgb kNavy{30, 40, 70};
const Eigen::AlignedBox3d kPoster(Eigen::Vector3d(3.994, 1.2, 1.0),
                                  Eigen::Vector3d(4.0, 1.8, 1.85));

Room poster_room(bool replaced) {
  Room r = synthetic::shell({4.0, 3.0, 2.8});
  r.find("wall_x1")->paint = solid(kCream);
  if (replaced) {
    r.add("poster", kPoster.min(), kPoster.max(), solid(kCream));
  } else {
    r.add("poster", kPoster.min(), kPoster.max(), [](const Eigen::Vector3d& q) {
      return std::fmod(q.z() - 1.0, 0.1) < 0.02 ? kCream : kNavy;
    });
  }
  return r;
}

struct Fixture {
  ColourNdt ndt;
  VisibilityMap visibility;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const Room room = poster_room(false);
    PointCloud all;
    std::uint32_t seed = 300;
    for (const Eigen::Vector3d& o :
         {Eigen::Vector3d(1.5, 1.2, 1.0), Eigen::Vector3d(2.0, 2.0, 1.0)}) {
      const PointCloud c = synthetic::scan(room, o, kStepDeg, kNoise, seed++);
      x.visibility.insert_scan(o.cast<float>(), c.positions);
      all.append(c);
    }
    all.fields.clear();
    normalise_illumination(all);
    x.ndt = build_colour_ndt(all).model;
    return x;
  }();
  return f;
}

Scan patrol_scan(bool replaced) {
  Scan s;
  s.id = replaced ? "replaced" : "same";
  s.sensor_origin = Eigen::Vector3d(1.8, 1.6, 1.0);
  s.points = synthetic::scan(poster_room(replaced), s.sensor_origin, kStepDeg, kNoise, 9);
  return s;
}

std::size_t colour_points_on_poster(const ScanDetection& d) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    n += (d.labels[i] == PointLabel::kColour &&
          kPoster.exteriorDistance(d.cloud.positions[i].cast<double>()) < 0.01)
             ? 1U
             : 0U;
  }
  return n;
}

std::size_t poster_points(const ScanDetection& d) {
  std::size_t n = 0;
  for (const Eigen::Vector3f& q : d.cloud.positions) {
    n += kPoster.exteriorDistance(q.cast<double>()) < 0.01 ? 1U : 0U;
  }
  return n;
}

ChangeDetector poster_detector(bool vanished_colours) {
  DetectionParams p;
  p.vanished_colours = vanished_colours;
  return ChangeDetector(fixture().ndt, &fixture().visibility, {}, p);
}

}  // namespace poster_test

TEST(VanishedColours, APosterReplacedByOneInTheWallsColourIsAColourRegion) {
  using namespace poster_test;
  const ChangeDetector without = poster_detector(false);
  const ChangeDetector with = poster_detector(true);
  const Scan s = patrol_scan(true);
  const ScanDetection a = without.detect(s, Transform::Identity());
  const ScanDetection b = with.detect(s, Transform::Identity());
  const std::size_t on_poster = poster_points(b);
  ASSERT_GT(on_poster, 500U);
  // The premise: point by point, the cream lines of the old poster (and the wall behind
  // it) explain the new cream poster.
  EXPECT_LT(colour_points_on_poster(a), on_poster / 10);
  // The navy Gaussians explain none of the points where they should explain most.
  EXPECT_GE(b.stats.colours_vanished, 1U);
  EXPECT_GE(colour_points_on_poster(b), on_poster * 8 / 10);
  std::size_t regions = 0;
  for (const ChangeRegion& r : b.regions) {
    if (r.kind != RegionKind::kColour) continue;
    ++regions;
    // The poster (0.85 x 0.6 m) and the wall around it as far as the navy Gaussians'
    // supports reach (up to ~0.25 m past its edges here), flat on the wall.
    EXPECT_GE(r.box.size()[0], 0.8F);
    EXPECT_LE(r.box.size()[0], 1.35F);
    EXPECT_GE(r.box.size()[1], 0.55F);
    EXPECT_LE(r.box.size()[1], 1.1F);
    EXPECT_LT(r.box.size()[2], 0.05F);
  }
  EXPECT_EQ(regions, 1U);
}

TEST(VanishedColours, TheUnchangedPosterRaisesNothing) {
  using namespace poster_test;
  const ScanDetection d = poster_detector(true).detect(patrol_scan(false), Transform::Identity());
  EXPECT_GT(d.stats.colours_tested, 0U);
  EXPECT_EQ(d.stats.colours_vanished, 0U);
  EXPECT_TRUE(d.regions.empty());
}

}  // namespace
}  // namespace patrol
