#include "core/detection/change_region.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <limits>

namespace patrol {

std::string_view to_string(PointLabel label) {
  switch (label) {
    case PointLabel::kUnchanged:
      return "unchanged";
    case PointLabel::kAppeared:
      return "appeared";
    case PointLabel::kColour:
      return "colour";
    case PointLabel::kDisappeared:
      return "disappeared";
    case PointLabel::kUnknown:
      return "unknown";
    case PointLabel::kInvalid:
      return "invalid";
  }
  return "?";
}

std::string_view to_string(RegionKind kind) {
  switch (kind) {
    case RegionKind::kAppeared:
      return "appeared";
    case RegionKind::kDisappeared:
      return "disappeared";
    case RegionKind::kColour:
      return "colour";
  }
  return "?";
}

std::array<Eigen::Vector3f, 8> OrientedBox::corners() const {
  std::array<Eigen::Vector3f, 8> c{};
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3f s((i & 1) != 0 ? 1.0F : -1.0F, (i & 2) != 0 ? 1.0F : -1.0F,
                            (i & 4) != 0 ? 1.0F : -1.0F);
    c[static_cast<std::size_t>(i)] = centre + axes * s.cwiseProduct(half_extents);
  }
  return c;
}

bool OrientedBox::contains(const Eigen::Vector3f& p, float margin) const {
  const Eigen::Vector3f local = axes.transpose() * (p - centre);
  return (local.cwiseAbs().array() <= half_extents.array() + margin).all();
}

OrientedBox oriented_box(std::span<const Eigen::Vector3f> points) {
  OrientedBox box;
  if (points.empty()) return box;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : points) mean += p.cast<double>();
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    cov += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  // Eigen sorts ascending; the box lists the largest extent first, right-handed.
  Eigen::Matrix3d axes;
  axes.col(0) = es.eigenvectors().col(2);
  axes.col(1) = es.eigenvectors().col(1);
  axes.col(2) = axes.col(0).cross(axes.col(1));
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3d local = axes.transpose() * (p.cast<double>() - mean);
    lo = lo.cwiseMin(local);
    hi = hi.cwiseMax(local);
  }
  box.axes = axes.cast<float>();
  box.centre = (mean + axes * (0.5 * (lo + hi))).cast<float>();
  box.half_extents = (0.5 * (hi - lo)).cast<float>();
  return box;
}

}  // namespace patrol
