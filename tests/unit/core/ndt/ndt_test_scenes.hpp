#pragma once

// Small synthetic scenes for the NDT tests: seeded, so every run sees the same points.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>

#include "core/cloud/point_cloud.hpp"

namespace patrol::ndt_test {

/// Colour of a point at (u, v) on a patch.
using Paint = std::function<Rgb(double u, double v)>;

inline Paint solid(Rgb c) {
  return [c](double, double) { return c; };
}

/// Adds `n` points uniform on the patch origin + u a + v b (u, v in [0, 1]), displaced
/// along `normal` by N(0, noise) metres, with colour paint(u, v) plus N(0, colour_noise)
/// per channel.
inline void add_patch(PointCloud& cloud, std::mt19937& rng, int n, const Eigen::Vector3d& origin,
                      const Eigen::Vector3d& a, const Eigen::Vector3d& b, double noise,
                      const Paint& paint, double colour_noise = 0.0) {
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Eigen::Vector3d normal = a.cross(b).normalized();
  const auto channel = [&](std::uint8_t v) {
    const double x = v + colour_noise * gauss(rng);
    return static_cast<std::uint8_t>(std::clamp(std::lround(x), 0L, 255L));
  };
  for (int i = 0; i < n; ++i) {
    const double u = uni(rng);
    const double v = uni(rng);
    const Eigen::Vector3d p = origin + u * a + v * b + noise * gauss(rng) * normal;
    const Rgb c = paint(u, v);
    cloud.push_back(p.cast<float>(), Rgb{channel(c.r), channel(c.g), channel(c.b)});
  }
}

}  // namespace patrol::ndt_test
