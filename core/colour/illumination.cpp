#include "core/colour/illumination.hpp"

#include <algorithm>
#include <cmath>

namespace patrol {
namespace {

// BT.601 analogue YUV, the one the paper names; RGB and Y in 0..1.
constexpr double kWr = 0.299;
constexpr double kWg = 0.587;
constexpr double kWb = 0.114;
constexpr double kUMax = 0.436;
constexpr double kVMax = 0.615;
constexpr double kTargetLuma = 0.5;

std::uint8_t to_byte(double v) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

}  // namespace

Rgb normalise_illumination(Rgb c, const IlluminationParams& params) {
  const double r = c.r / 255.0;
  const double g = c.g / 255.0;
  const double b = c.b / 255.0;
  const double y = kWr * r + kWg * g + kWb * b;
  double u = kUMax / (1.0 - kWb) * (b - y);
  double v = kVMax / (1.0 - kWr) * (r - y);
  if (params.mode == IlluminationNormalisation::kChromaticity) {
    const double scale = y < params.min_luma ? 0.0 : kTargetLuma / y;
    u *= scale;
    v *= scale;
  }
  // Offsets of R, G, B from the target luma for this chroma (inverse BT.601).
  const double dr = v * (1.0 - kWr) / kVMax;
  const double db = u * (1.0 - kWb) / kUMax;
  const double dg = -(kWr * dr + kWb * db) / kWg;
  // A saturated colour brought up to Y = 0.5 can leave the RGB cube; shrinking its
  // chroma keeps hue and luma, where clamping each channel would shift both.
  double s = 1.0;
  for (double d : {dr, dg, db}) {
    if (std::abs(d) > kTargetLuma) s = std::min(s, kTargetLuma / std::abs(d));
  }
  return {to_byte(kTargetLuma + s * dr), to_byte(kTargetLuma + s * dg),
          to_byte(kTargetLuma + s * db)};
}

void normalise_illumination(PointCloud& cloud, const IlluminationParams& params) {
  for (std::size_t i = 0; i < cloud.colours.size(); ++i) {
    if (cloud.colour_valid[i] != 0)
      cloud.colours[i] = normalise_illumination(cloud.colours[i], params);
  }
}

}  // namespace patrol
