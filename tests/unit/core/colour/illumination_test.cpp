#include "core/colour/illumination.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

namespace patrol {
namespace {

int max_channel_difference(Rgb a, Rgb b) {
  return std::max({std::abs(a.r - b.r), std::abs(a.g - b.g), std::abs(a.b - b.b)});
}

Rgb scaled(Rgb c, double k) {
  auto s = [k](std::uint8_t v) { return static_cast<std::uint8_t>(std::lround(v * k)); };
  return {s(c.r), s(c.g), s(c.b)};
}

double luma(Rgb c) { return (0.299 * c.r + 0.587 * c.g + 0.114 * c.b) / 255.0; }

TEST(Illumination, GreyBecomesMidGreyInBothModes) {
  for (auto mode :
       {IlluminationNormalisation::kPaperConstantY, IlluminationNormalisation::kChromaticity}) {
    const Rgb n = normalise_illumination(Rgb{30, 30, 30}, {mode});
    EXPECT_EQ(n, (Rgb{128, 128, 128}));
  }
}

TEST(Illumination, OutputHasConstantLuma) {
  for (Rgb c : {Rgb{200, 40, 40}, Rgb{20, 180, 60}, Rgb{90, 90, 240}, Rgb{250, 250, 10}}) {
    const Rgb n = normalise_illumination(c);
    // Only 8-bit rounding remains: well under 1 % of full scale.
    EXPECT_NEAR(luma(n), 0.5, 0.005) << int(c.r) << "," << int(c.g) << "," << int(c.b);
  }
}

TEST(Illumination, ChromaticityIsInvariantToGain) {
  const Rgb orange{200, 110, 50};
  const Rgb bright = normalise_illumination(orange);
  const Rgb dark = normalise_illumination(scaled(orange, 0.6));
  // Only 8-bit rounding of the darkened colour remains: a couple of units.
  EXPECT_LE(max_channel_difference(bright, dark), 3);
}

TEST(Illumination, PaperModeIsNotInvariantToGain) {
  // The printed method keeps U, V: a 0.6x darker light desaturates the colour by tens
  // of units. This is why kChromaticity is the default (see illumination.hpp).
  const IlluminationParams paper{IlluminationNormalisation::kPaperConstantY};
  const Rgb orange{200, 110, 50};
  const Rgb bright = normalise_illumination(orange, paper);
  const Rgb dark = normalise_illumination(scaled(orange, 0.6), paper);
  EXPECT_GE(max_channel_difference(bright, dark), 20);
}

TEST(Illumination, DifferentHueOfSameBrightnessStaysDifferent) {
  const Rgb red{180, 60, 60};
  const Rgb green{60, 121, 60};  // about the same luma as red
  ASSERT_NEAR(luma(red), luma(green), 0.02);
  EXPECT_GE(max_channel_difference(normalise_illumination(red), normalise_illumination(green)), 60);
}

TEST(Illumination, BlackHasNoChroma) {
  EXPECT_EQ(normalise_illumination(Rgb{4, 0, 2}), (Rgb{128, 128, 128}));
}

TEST(Illumination, CloudSkipsUncolouredPoints) {
  PointCloud c;
  c.push_back({0, 0, 0}, {200, 10, 10});
  c.push_back({0, 0, 0}, {200, 10, 10}, false);
  normalise_illumination(c);
  EXPECT_NE(c.colours[0], (Rgb{200, 10, 10}));
  EXPECT_EQ(c.colours[1], (Rgb{200, 10, 10}));
}

}  // namespace
}  // namespace patrol
