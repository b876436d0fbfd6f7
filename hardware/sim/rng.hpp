#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>

namespace patrol::sim {

/// SplitMix64 finaliser: a well-mixed 64-bit hash. Used as a counter-based generator
/// (hash of seed and position) so that textures and sensor noise are reproducible on
/// every platform, independent of evaluation order (std:: distributions are not).
inline std::uint64_t mix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27U)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31U);
}

/// The hash of a seed and up to three integer coordinates.
inline std::uint64_t hash_coords(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0,
                                 std::uint64_t c = 0) {
  return mix64(mix64(mix64(seed ^ mix64(a)) ^ b) ^ c);
}

/// A hash mapped to [0, 1).
inline double hash_unit(std::uint64_t h) {
  return static_cast<double>(h >> 11U) * (1.0 / 9007199254740992.0);  // 2^-53
}

/// A small deterministic generator: uniform doubles and standard normals.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(mix64(seed)) {}
  std::uint64_t next() { return mix64(state_++); }
  double uniform() { return hash_unit(next()); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  int uniform_int(int lo, int hi_inclusive) {
    return lo + static_cast<int>(uniform() * (hi_inclusive - lo + 1));
  }
  /// Box-Muller; `1 - u` keeps the logarithm finite.
  double normal() {
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::uint64_t state_;
};

}  // namespace patrol::sim
