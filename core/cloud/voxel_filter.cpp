#include "core/cloud/voxel_filter.hpp"

#include <cmath>
#include <cstdint>
#include <unordered_map>

namespace patrol {

PointCloud voxel_downsample(const PointCloud& cloud, double voxel_m) {
  PointCloud out;
  if (voxel_m <= 0.0) {
    out.positions = cloud.positions;
    out.colours = cloud.colours;
    out.colour_valid = cloud.colour_valid;
    return out;
  }
  struct Acc {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Vector3d colour = Eigen::Vector3d::Zero();
    std::uint32_t n = 0;
    std::uint32_t coloured = 0;
  };
  std::vector<Acc> acc;
  std::unordered_map<std::uint64_t, std::uint32_t> slot;
  slot.reserve(cloud.size() / 4 + 1);
  const double inv = 1.0 / voxel_m;
  // 21 bits per axis (+-2^20 voxels): wraps only beyond 10 km at centimetre voxels.
  const auto key = [&](const Eigen::Vector3f& p) {
    std::uint64_t k = 0;
    for (int a = 0; a < 3; ++a) {
      const auto v =
          static_cast<std::int64_t>(std::floor(static_cast<double>(p[a]) * inv)) + (1 << 20);
      k = (k << 21) | (static_cast<std::uint64_t>(v) & 0x1FFFFFU);
    }
    return k;
  };
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.positions[i];
    if (!p.allFinite()) continue;
    const auto [it, fresh] = slot.try_emplace(key(p), static_cast<std::uint32_t>(acc.size()));
    if (fresh) acc.emplace_back();
    Acc& a = acc[it->second];
    a.sum += p.cast<double>();
    ++a.n;
    if (cloud.is_coloured(i)) {
      const Rgb c = cloud.colours[i];
      a.colour += Eigen::Vector3d(c.r, c.g, c.b);
      ++a.coloured;
    }
  }
  out.reserve(acc.size());
  const bool colour = cloud.has_colour();
  for (const Acc& a : acc) {
    const Eigen::Vector3f p = (a.sum / static_cast<double>(a.n)).cast<float>();
    if (!colour) {
      out.push_back(p);
      continue;
    }
    Rgb c;
    if (a.coloured > 0) {
      const Eigen::Vector3d m = a.colour / static_cast<double>(a.coloured);
      c = {static_cast<std::uint8_t>(std::lround(m.x())),
           static_cast<std::uint8_t>(std::lround(m.y())),
           static_cast<std::uint8_t>(std::lround(m.z()))};
    }
    out.push_back(p, c, a.coloured > 0);
  }
  return out;
}

}  // namespace patrol
