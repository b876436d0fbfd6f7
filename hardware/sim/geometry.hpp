#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <utility>

namespace patrol::sim {

/// The three primitive shapes a scene is built from.
enum class Shape : std::uint8_t {
  quad,      ///< a rectangle, two-sided, in the local x-y plane
  box,       ///< an oriented box
  cylinder,  ///< a capped cylinder along the local z axis
};

/// An axis-aligned box in the world frame (the BVH's bounding volume).
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-1e300);

  void extend(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void extend(const Aabb& b) {
    min = min.cwiseMin(b.min);
    max = max.cwiseMax(b.max);
  }
  Eigen::Vector3d centre() const { return 0.5 * (min + max); }
  bool empty() const { return (min.array() > max.array()).any(); }
};

/// A box with a pose: the frame of a scene object, of a ground-truth change region.
struct OrientedBox {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();        ///< metres
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< columns: box axes in the frame
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  ///< metres, along the box axes

  /// True when `p` lies inside the box grown by `margin` metres on every side.
  bool contains(const Eigen::Vector3d& p, double margin = 0.0) const;
  double volume() const { return 8.0 * half_extents.prod(); }
  /// The axis-aligned box around it.
  Aabb bounds() const;
};

/// One primitive in the world frame. Its local frame has its origin at `centre` and axes
/// the columns of `rotation`; `half` holds the half sizes along the local axes:
/// quad (half width, half height, 0), box (half extents), cylinder (radius, radius,
/// half height).
struct Primitive {
  Shape shape = Shape::box;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< world_from_local
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  int object_id = -1;   ///< stable id of the scene object it belongs to
  int material = -1;    ///< index into the world's materials
  bool window = false;  ///< a laser passes through it, a camera sees it
  /// Offset (metres) added to the texture coordinates, so that surfaces sharing a tiled
  /// material show different parts of it (no repeated pattern across objects).
  Eigen::Vector2d uv_offset = Eigen::Vector2d::Zero();

  Aabb bounds() const;
};

/// Where a ray meets a primitive, in the primitive's terms.
struct LocalHit {
  double t = 0.0;                                    ///< distance along the unit ray
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< world frame, unit, facing the ray
  /// Texture coordinates: metres along the surface from the face's lower-left corner
  /// (u to the right, v up, when looking at the face from outside).
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  Eigen::Vector2d face_size = Eigen::Vector2d::Zero();  ///< metres, the face's (u, v) size
  /// Which face: quad 0 front (+z side), 1 back; box 2 * axis + (1 if the + side);
  /// cylinder 0 side, 1 bottom cap, 2 top cap.
  int face = 0;
};

/// Number of faces `describe_hit` distinguishes for a shape.
int face_count(Shape shape);

/// The (u, v) size in metres of face `face` of `prim`.
Eigen::Vector2d face_size(const Primitive& prim, int face);

/// The world point and outward unit normal at texture coordinates `uv` (metres, as
/// `describe_hit` reports them) on face `face`: the inverse of describe_hit's mapping.
std::pair<Eigen::Vector3d, Eigen::Vector3d> surface_point(const Primitive& prim, int face,
                                                          const Eigen::Vector2d& uv);

/// The nearest intersection of the ray `origin + t dir` (dir a unit vector) with `prim`
/// for t in (t_min, t_max), or nullopt. A ray starting inside a box or a cylinder hits
/// its inside wall. Grazing rays (tangent to a face or a cylinder) count as a miss when
/// they touch it in a single point and as a hit when they run inside a face's edge.
std::optional<double> intersect(const Primitive& prim, const Eigen::Vector3d& origin,
                                const Eigen::Vector3d& dir, double t_min, double t_max);

/// Surface details (normal, texture coordinates) of a hit at distance `t` found by
/// `intersect`.
LocalHit describe_hit(const Primitive& prim, const Eigen::Vector3d& origin,
                      const Eigen::Vector3d& dir, double t);

}  // namespace patrol::sim
