#include "hardware/sim/geometry.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

namespace patrol::sim {
namespace {

// Closed-form answers are exact up to floating-point rounding of a few operations.
constexpr double kTol = 1e-9;
constexpr double kInf = 1e9;

Primitive make(Shape shape, const Eigen::Vector3d& centre, const Eigen::Vector3d& half,
               double yaw = 0.0) {
  Primitive p;
  p.shape = shape;
  p.centre = centre;
  p.half = half;
  p.rotation = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return p;
}

TEST(RayBox, HitsNearFaceAtClosedFormDistance) {
  const Primitive box = make(Shape::box, {0, 0, 0}, {1, 2, 3});
  const Eigen::Vector3d o(-5, 0.5, -1), d(1, 0, 0);
  const auto t = intersect(box, o, d, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 4.0, kTol);
  const LocalHit h = describe_hit(box, o, d, *t);
  EXPECT_NEAR((h.normal - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0, kTol);
  // -x face seen from outside: u runs along -y, v along +z from the lower-left corner.
  EXPECT_NEAR(h.uv.x(), 2.0 - 0.5, kTol);
  EXPECT_NEAR(h.uv.y(), 3.0 - 1.0, kTol);
  EXPECT_NEAR(h.face_size.x(), 4.0, kTol);
  EXPECT_NEAR(h.face_size.y(), 6.0, kTol);
}

TEST(RayBox, RotatedBoxCornerDistance) {
  // A unit cube turned 45 deg: its corner points at the ray, sqrt(2) from the centre.
  const Primitive box = make(Shape::box, {0, 0, 0}, {1, 1, 1}, M_PI / 4);
  const auto t = intersect(box, {-5, 0, 0}, {1, 0, 0}, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 5.0 - std::sqrt(2.0), kTol);
}

TEST(RayBox, MissesBesideAndBeyondRange) {
  const Primitive box = make(Shape::box, {0, 0, 0}, {1, 2, 3});
  EXPECT_FALSE(intersect(box, {-5, 2.5, 0}, {1, 0, 0}, 0.0, kInf));
  EXPECT_FALSE(intersect(box, {-5, 0, 0}, {-1, 0, 0}, 0.0, kInf));  // pointing away
  EXPECT_FALSE(intersect(box, {-5, 0, 0}, {1, 0, 0}, 0.0, 3.9));    // beyond max range
}

TEST(RayBox, OriginInsideHitsFarWallFromInside) {
  const Primitive box = make(Shape::box, {0, 0, 0}, {1, 2, 3});
  const Eigen::Vector3d o(0, 0, 0), d(0, 1, 0);
  const auto t = intersect(box, o, d, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 2.0, kTol);
  // The normal faces the ray: inward on the +y wall.
  EXPECT_NEAR((describe_hit(box, o, d, *t).normal - Eigen::Vector3d(0, -1, 0)).norm(), 0.0, kTol);
}

TEST(RayBox, GrazingCornerIsAMissEdgeRunIsAHit) {
  const Primitive box = make(Shape::box, {0, 0, 0}, {1, 2, 3});
  // x + y = 3 in z = 0 touches the box only at its vertical edge (1, 2).
  EXPECT_FALSE(intersect(box, {3, 0, 0}, Eigen::Vector3d(-1, 1, 0).normalized(), 0.0, kInf));
  // A ray lying in the top face's plane across the face has a chord: documented hit.
  const auto t = intersect(box, {-5, 0, 3}, {1, 0, 0}, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 4.0, kTol);
}

TEST(RayQuad, HitFromBothSidesWithTextureCoordinates) {
  Primitive quad = make(Shape::quad, {0, 0, 1}, {1.0, 0.5, 0.0});
  const Eigen::Vector3d o(0.5, 0.2, 3), d(0, 0, -1);
  const auto t = intersect(quad, o, d, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 2.0, kTol);
  const LocalHit h = describe_hit(quad, o, d, *t);
  EXPECT_NEAR(h.uv.x(), 1.5, kTol);
  EXPECT_NEAR(h.uv.y(), 0.7, kTol);
  EXPECT_NEAR(h.normal.z(), 1.0, kTol);
  // Two-sided: from below the normal flips to face the ray.
  const auto t2 = intersect(quad, {0, 0, -1}, {0, 0, 1}, 0.0, kInf);
  ASSERT_TRUE(t2);
  EXPECT_NEAR(*t2, 2.0, kTol);
  EXPECT_NEAR(describe_hit(quad, {0, 0, -1}, {0, 0, 1}, *t2).normal.z(), -1.0, kTol);
}

TEST(RayQuad, MissesOutsideParallelAndInPlane) {
  const Primitive quad = make(Shape::quad, {0, 0, 1}, {1.0, 0.5, 0.0});
  EXPECT_FALSE(intersect(quad, {1.2, 0, 3}, {0, 0, -1}, 0.0, kInf));  // beside
  EXPECT_FALSE(intersect(quad, {-5, 0, 2}, {1, 0, 0}, 0.0, kInf));    // parallel above
  EXPECT_FALSE(intersect(quad, {-5, 0, 1}, {1, 0, 0}, 0.0, kInf));    // grazing in plane
  EXPECT_FALSE(intersect(quad, {0, 0, 3}, {0, 0, -1}, 0.0, 1.99));    // beyond range
  // A slanted ray: hits the plane z = 1 at x = 0.5 from (3.5, 0, 4) along (-1, 0, -1).
  const auto t = intersect(quad, {3.5, 0, 4}, Eigen::Vector3d(-1, 0, -1).normalized(), 0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 3.0 * std::sqrt(2.0), kTol);
}

TEST(RayCylinder, SideHitsAtClosedFormChord) {
  // Radius 0.5, height 2, standing on z = 0.
  const Primitive cyl = make(Shape::cylinder, {0, 0, 1}, {0.5, 0.5, 1.0});
  const auto t = intersect(cyl, {-3, 0, 1}, {1, 0, 0}, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 2.5, kTol);
  EXPECT_NEAR(
      (describe_hit(cyl, {-3, 0, 1}, {1, 0, 0}, *t).normal - Eigen::Vector3d(-1, 0, 0)).norm(), 0.0,
      kTol);
  // Off-centre by 0.3: the chord's half length is sqrt(0.5^2 - 0.3^2) = 0.4.
  const auto t_off = intersect(cyl, {-3, 0.3, 1}, {1, 0, 0}, 0.0, kInf);
  ASSERT_TRUE(t_off);
  EXPECT_NEAR(*t_off, 3.0 - 0.4, kTol);
}

TEST(RayCylinder, TangentAndAboveMiss) {
  const Primitive cyl = make(Shape::cylinder, {0, 0, 1}, {0.5, 0.5, 1.0});
  EXPECT_FALSE(intersect(cyl, {-3, 0.5, 1}, {1, 0, 0}, 0.0, kInf));   // tangent: one line
  EXPECT_FALSE(intersect(cyl, {-3, 0.51, 1}, {1, 0, 0}, 0.0, kInf));  // beside
  EXPECT_FALSE(intersect(cyl, {-3, 0, 2.01}, {1, 0, 0}, 0.0, kInf));  // over the top
}

TEST(RayCylinder, CapInsideAndTiltedAxis) {
  const Primitive cyl = make(Shape::cylinder, {0, 0, 1}, {0.5, 0.5, 1.0});
  const auto cap = intersect(cyl, {0.1, 0.1, 5}, {0, 0, -1}, 0.0, kInf);
  ASSERT_TRUE(cap);
  EXPECT_NEAR(*cap, 3.0, kTol);
  EXPECT_NEAR(describe_hit(cyl, {0.1, 0.1, 5}, {0, 0, -1}, *cap).normal.z(), 1.0, kTol);
  const auto inside = intersect(cyl, {0, 0, 1}, {1, 0, 0}, 0.0, kInf);
  ASSERT_TRUE(inside);
  EXPECT_NEAR(*inside, 0.5, kTol);
  // Lying along x: a ray straight down meets it at z = 0.5 above its axis.
  Primitive lying = make(Shape::cylinder, {0, 0, 0}, {0.5, 0.5, 1.0});
  lying.rotation = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const auto t = intersect(lying, {0.9, 0, 5}, {0, 0, -1}, 0.0, kInf);
  ASSERT_TRUE(t);
  EXPECT_NEAR(*t, 4.5, kTol);
  EXPECT_FALSE(intersect(lying, {1.1, 0, 5}, {0, 0, -1}, 0.0, kInf));  // past its end
}

TEST(SurfacePoint, InvertsDescribeHitOnEveryShapeAndFace) {
  // Rays from many directions at a turned box, a tilted quad and a tilted cylinder: the
  // point and outward normal rebuilt from (face, uv) are the hit's.
  std::vector<Primitive> prims = {make(Shape::box, {0.3, -0.2, 1.0}, {0.4, 0.7, 0.25}, 0.6),
                                  make(Shape::quad, {0.0, 0.5, 1.0}, {0.8, 0.3, 0.0}, -1.1),
                                  make(Shape::cylinder, {-0.2, 0.1, 0.8}, {0.35, 0.35, 0.6}, 0.4)};
  prims[1].rotation =
      prims[1].rotation * Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()).toRotationMatrix();
  prims[2].rotation =
      prims[2].rotation * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (const Primitive& prim : prims) {
    std::vector<int> faces_seen(static_cast<std::size_t>(face_count(prim.shape)), 0);
    for (int i = 0; i < 400; ++i) {
      // Origins on a sphere of radius 4 around the primitive, aimed near its centre.
      const double a = 0.37 * i, b = std::acos(1.0 - 2.0 * (i + 0.5) / 400.0);
      const Eigen::Vector3d o =
          prim.centre +
          4.0 * Eigen::Vector3d(std::cos(a) * std::sin(b), std::sin(a) * std::sin(b), std::cos(b));
      const Eigen::Vector3d target =
          prim.centre + 0.2 * Eigen::Vector3d(std::sin(1.3 * i), std::cos(0.7 * i), 0.0);
      const Eigen::Vector3d d = (target - o).normalized();
      const auto t = intersect(prim, o, d, 0.0, kInf);
      if (!t) continue;
      const LocalHit h = describe_hit(prim, o, d, *t);
      ASSERT_GE(h.face, 0);
      ASSERT_LT(h.face, face_count(prim.shape));
      ++faces_seen[static_cast<std::size_t>(h.face)];
      EXPECT_NEAR((face_size(prim, h.face) - h.face_size).norm(), 0.0, kTol);
      const auto [p, n] = surface_point(prim, h.face, h.uv);
      EXPECT_NEAR((p - (o + *t * d)).norm(), 0.0, kTol) << "shape " << int(prim.shape);
      // From outside the outward normal is the one facing the ray (quad: the side hit).
      EXPECT_NEAR((n - h.normal).norm(), 0.0, kTol) << "shape " << int(prim.shape);
    }
    for (const int seen : faces_seen) EXPECT_GT(seen, 0) << "shape " << int(prim.shape);
  }
}

TEST(OrientedBox, ContainsAndBounds) {
  const OrientedBox b{{1, 2, 0},
                      Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                      {1, 1, 1}};
  EXPECT_TRUE(b.contains({1 + 1.4, 2, 0}));  // along the diagonal: corner at sqrt(2)
  EXPECT_FALSE(b.contains({1 + 1.0, 2 + 1.0, 0}));
  EXPECT_TRUE(b.contains({1 + 1.0, 2 + 1.0, 0}, 0.5));
  const Aabb a = b.bounds();
  EXPECT_NEAR(a.max.x() - a.min.x(), 2.0 * std::sqrt(2.0), kTol);
  EXPECT_NEAR(b.volume(), 8.0, kTol);
}

}  // namespace
}  // namespace patrol::sim
