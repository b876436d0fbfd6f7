#pragma once

#include "core/cloud/point_cloud.hpp"

namespace patrol {

/// How colours are made invariant to the lighting before they enter the model (Sec. IV-B).
enum class IlluminationNormalisation {
  /// The paper as printed: RGB -> YUV, Y := 0.5, -> RGB. U and V keep their magnitude,
  /// so a darker light still shrinks them towards grey: a 0.6x gain moves a saturated
  /// colour by tens of RGB units, far above the colour noise floor.
  kPaperConstantY,
  /// Y := 0.5 and U, V scaled by 0.5 / Y: the chromaticity, which a global gain leaves
  /// unchanged (RGB * k scales Y, U and V alike). Below `kMinLuma` the chroma of a
  /// pixel is mostly sensor noise, so it is taken as grey.
  kChromaticity,
};

struct IlluminationParams {
  IlluminationNormalisation mode = IlluminationNormalisation::kChromaticity;
  /// Luma (0..1) below which a colour counts as black: its chroma is not measurable.
  double min_luma = 0.04;
};

/// The colour `c` with its intensity set to the constant 0.5 (BT.601 YUV), clamped to 0..255.
Rgb normalise_illumination(Rgb c, const IlluminationParams& params = {});

/// Normalises every colour of `cloud` in place; uncoloured points are left as they are.
void normalise_illumination(PointCloud& cloud, const IlluminationParams& params = {});

}  // namespace patrol
