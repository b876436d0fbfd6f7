#include "hardware/sim/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace patrol::sim {

namespace {

// Below this a direction component counts as zero: the ray is parallel to that plane.
constexpr double kParallel = 1e-12;

}  // namespace

bool OrientedBox::contains(const Eigen::Vector3d& p, double margin) const {
  const Eigen::Vector3d local = rotation.transpose() * (p - centre);
  return (local.cwiseAbs().array() <= (half_extents.array() + margin)).all();
}

Aabb OrientedBox::bounds() const {
  // The extent of a rotated box along each world axis is |R| h.
  const Eigen::Vector3d extent = rotation.cwiseAbs() * half_extents;
  return Aabb{centre - extent, centre + extent};
}

Aabb Primitive::bounds() const {
  Eigen::Vector3d h = half;
  if (shape == Shape::quad) h.z() = 0.0;
  return OrientedBox{centre, rotation, h}.bounds();
}

std::optional<double> intersect(const Primitive& prim, const Eigen::Vector3d& origin,
                                const Eigen::Vector3d& dir, double t_min, double t_max) {
  // Everything is solved in the primitive's local frame, where the shapes are canonical.
  const Eigen::Vector3d o = prim.rotation.transpose() * (origin - prim.centre);
  const Eigen::Vector3d d = prim.rotation.transpose() * dir;
  const Eigen::Vector3d& h = prim.half;

  switch (prim.shape) {
    case Shape::quad: {
      if (std::abs(d.z()) < kParallel) return std::nullopt;  // in or parallel to the plane
      const double t = -o.z() / d.z();
      if (t <= t_min || t >= t_max) return std::nullopt;
      const double x = o.x() + t * d.x();
      const double y = o.y() + t * d.y();
      if (std::abs(x) > h.x() || std::abs(y) > h.y()) return std::nullopt;
      return t;
    }
    case Shape::box: {
      // Slab test (Kay & Kajiya): the chord of the ray inside all three slabs.
      double t_near = -std::numeric_limits<double>::infinity();
      double t_far = std::numeric_limits<double>::infinity();
      for (int i = 0; i < 3; ++i) {
        if (std::abs(d[i]) < kParallel) {
          if (std::abs(o[i]) > h[i]) return std::nullopt;
          continue;
        }
        double t1 = (-h[i] - o[i]) / d[i];
        double t2 = (h[i] - o[i]) / d[i];
        if (t1 > t2) std::swap(t1, t2);
        t_near = std::max(t_near, t1);
        t_far = std::min(t_far, t2);
      }
      // A chord of zero length touches an edge or a corner only: a miss.
      if (!(t_near < t_far)) return std::nullopt;
      if (t_near > t_min && t_near < t_max) return t_near;
      if (t_far > t_min && t_far < t_max) return t_far;  // origin inside: the far wall
      return std::nullopt;
    }
    case Shape::cylinder: {
      const double r = h.x();
      double best = t_max;
      bool found = false;
      const auto consider = [&](double t) {
        if (t > t_min && t < best) {
          best = t;
          found = true;
        }
      };
      // Side: (ox + t dx)^2 + (oy + t dy)^2 = r^2 with |z| <= half height.
      const double a = d.x() * d.x() + d.y() * d.y();
      if (a > kParallel) {
        const double b = o.x() * d.x() + o.y() * d.y();  // half of the usual b
        const double c = o.x() * o.x() + o.y() * o.y() - r * r;
        const double disc = b * b - a * c;
        if (disc > 0.0) {  // disc == 0 is a tangent ray touching one line: a miss
          const double s = std::sqrt(disc);
          for (const double t : {(-b - s) / a, (-b + s) / a}) {
            if (std::abs(o.z() + t * d.z()) <= h.z()) consider(t);
          }
        }
      }
      // Caps: z = +-half height with x^2 + y^2 <= r^2.
      if (std::abs(d.z()) > kParallel) {
        for (const double zc : {-h.z(), h.z()}) {
          const double t = (zc - o.z()) / d.z();
          const double x = o.x() + t * d.x();
          const double y = o.y() + t * d.y();
          if (x * x + y * y <= r * r) consider(t);
        }
      }
      if (!found) return std::nullopt;
      return best;
    }
  }
  return std::nullopt;
}

LocalHit describe_hit(const Primitive& prim, const Eigen::Vector3d& origin,
                      const Eigen::Vector3d& dir, double t) {
  const Eigen::Vector3d p = prim.rotation.transpose() * (origin + t * dir - prim.centre);
  const Eigen::Vector3d& h = prim.half;
  LocalHit hit;
  hit.t = t;
  Eigen::Vector3d n_local = Eigen::Vector3d::UnitZ();

  switch (prim.shape) {
    case Shape::quad:
      hit.uv = {p.x() + h.x(), p.y() + h.y()};
      hit.face_size = {2.0 * h.x(), 2.0 * h.y()};
      hit.face = (prim.rotation.col(2).dot(dir) > 0.0) ? 1 : 0;  // seen from behind
      break;
    case Shape::box: {
      // The face is the axis along which the point is closest to the box surface.
      int axis = 0;
      double best = std::numeric_limits<double>::infinity();
      for (int i = 0; i < 3; ++i) {
        const double gap = std::abs(h[i] - std::abs(p[i]));
        if (gap < best) {
          best = gap;
          axis = i;
        }
      }
      const bool positive = p[axis] >= 0.0;
      hit.face = 2 * axis + (positive ? 1 : 0);
      n_local = Eigen::Vector3d::Zero();
      n_local[axis] = positive ? 1.0 : -1.0;
      // (u, v) as seen from outside the face, v up on the vertical faces.
      if (axis == 0) {
        hit.uv = {positive ? p.y() + h.y() : h.y() - p.y(), p.z() + h.z()};
        hit.face_size = {2.0 * h.y(), 2.0 * h.z()};
      } else if (axis == 1) {
        hit.uv = {positive ? h.x() - p.x() : p.x() + h.x(), p.z() + h.z()};
        hit.face_size = {2.0 * h.x(), 2.0 * h.z()};
      } else {
        hit.uv = {p.x() + h.x(), positive ? p.y() + h.y() : h.y() - p.y()};
        hit.face_size = {2.0 * h.x(), 2.0 * h.y()};
      }
      break;
    }
    case Shape::cylinder: {
      const double r = h.x();
      const double radial = std::hypot(p.x(), p.y());
      if (std::abs(std::abs(p.z()) - h.z()) < std::abs(radial - r)) {  // on a cap
        const bool top = p.z() >= 0.0;
        hit.face = top ? 2 : 1;
        n_local = Eigen::Vector3d(0.0, 0.0, top ? 1.0 : -1.0);
        hit.uv = {p.x() + r, top ? p.y() + r : r - p.y()};
        hit.face_size = {2.0 * r, 2.0 * r};
      } else {
        n_local = radial > 0.0 ? Eigen::Vector3d(p.x() / radial, p.y() / radial, 0.0)
                               : Eigen::Vector3d::UnitX();
        hit.face = 0;
        hit.uv = {r * (std::atan2(p.y(), p.x()) + std::numbers::pi), p.z() + h.z()};
        hit.face_size = {2.0 * std::numbers::pi * r, 2.0 * h.z()};
      }
      break;
    }
  }
  hit.normal = prim.rotation * n_local;
  if (hit.normal.dot(dir) > 0.0) hit.normal = -hit.normal;  // face the ray (inside hits too)
  return hit;
}

int face_count(Shape shape) {
  switch (shape) {
    case Shape::quad:
      return 2;
    case Shape::box:
      return 6;
    case Shape::cylinder:
      return 3;
  }
  return 0;
}

Eigen::Vector2d face_size(const Primitive& prim, int face) {
  const Eigen::Vector3d& h = prim.half;
  switch (prim.shape) {
    case Shape::quad:
      return {2.0 * h.x(), 2.0 * h.y()};
    case Shape::box: {
      const int axis = face / 2;
      if (axis == 0) return {2.0 * h.y(), 2.0 * h.z()};
      if (axis == 1) return {2.0 * h.x(), 2.0 * h.z()};
      return {2.0 * h.x(), 2.0 * h.y()};
    }
    case Shape::cylinder:
      if (face == 0) return {2.0 * std::numbers::pi * h.x(), 2.0 * h.z()};
      return {2.0 * h.x(), 2.0 * h.x()};
  }
  return Eigen::Vector2d::Zero();
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> surface_point(const Primitive& prim, int face,
                                                          const Eigen::Vector2d& uv) {
  const Eigen::Vector3d& h = prim.half;
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  switch (prim.shape) {
    case Shape::quad:
      p = {uv.x() - h.x(), uv.y() - h.y(), 0.0};
      n = Eigen::Vector3d(0.0, 0.0, face == 1 ? -1.0 : 1.0);
      break;
    case Shape::box: {
      const int axis = face / 2;
      const bool positive = face % 2 == 1;
      n = Eigen::Vector3d::Zero();
      n[axis] = positive ? 1.0 : -1.0;
      // Inverse of the per-face (u, v) layout in describe_hit.
      if (axis == 0) {
        p = {positive ? h.x() : -h.x(), positive ? uv.x() - h.y() : h.y() - uv.x(), uv.y() - h.z()};
      } else if (axis == 1) {
        p = {positive ? h.x() - uv.x() : uv.x() - h.x(), positive ? h.y() : -h.y(), uv.y() - h.z()};
      } else {
        p = {uv.x() - h.x(), positive ? uv.y() - h.y() : h.y() - uv.y(), positive ? h.z() : -h.z()};
      }
      break;
    }
    case Shape::cylinder: {
      const double r = h.x();
      if (face == 0) {
        const double angle = uv.x() / r - std::numbers::pi;
        p = {r * std::cos(angle), r * std::sin(angle), uv.y() - h.z()};
        n = {std::cos(angle), std::sin(angle), 0.0};
      } else {
        const bool top = face == 2;
        p = {uv.x() - r, top ? uv.y() - r : r - uv.y(), top ? h.z() : -h.z()};
        n = Eigen::Vector3d(0.0, 0.0, top ? 1.0 : -1.0);
      }
      break;
    }
  }
  return {prim.centre + prim.rotation * p, prim.rotation * n};
}

}  // namespace patrol::sim
