#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "core/cloud/point_cloud.hpp"

namespace patrol::sim {

/// The kinds of surface material a scene can use (docs/scene-format.md, "materials").
enum class TextureKind : std::uint8_t {
  solid,    ///< one colour
  noise,    ///< fractal value noise around a base colour, optional accent and speckles
  checker,  ///< two-colour checkerboard
  tiles,    ///< square tiles with grout lines and per-tile colour variation
  wood,     ///< wood grain: warped rings along u
  poster,   ///< a printed sheet (text lines and random shapes) stretched over the face
};

/// A material as the scene file describes it. Tiled kinds (all but poster) are laid out
/// in metres on the surface and repeat every `period_m`; a poster covers its face once.
struct MaterialSpec {
  std::string name;
  TextureKind kind = TextureKind::solid;
  /// solid: [colour]; noise: [base] or [base, accent]; checker: [a, b];
  /// tiles: [tile, grout]; wood: [light, dark]; poster: [background, palette...].
  std::vector<Rgb> colours;
  double feature_m = 0.1;         ///< noise blob / checker square / tile side / wood ring, metres
  double contrast = 0.3;          ///< relative brightness variation (noise, tiles, wood grain)
  double line_m = 0.006;          ///< grout width (tiles), metres
  double period_m = 2.0;          ///< size of the repeating texture sheet (tiled kinds), metres
  double texels_per_m = 200.0;    ///< texture resolution of tiled kinds (5 mm texels)
  double speckles_per_m2 = 0.0;   ///< random small dots (tiled kinds), per m^2
  double speckle_m = 0.012;       ///< largest dot radius, metres (the smallest is one texel)
  double speckle_contrast = 0.5;  ///< dots differ from the surface by about this fraction
  std::vector<std::string> text;  ///< poster: lines of printed text, top to bottom
  int shapes = 12;                ///< poster: number of random shapes
  int width_px = 480;             ///< poster image size, texels
  int height_px = 640;
  std::uint64_t seed = 1;  ///< every random choice of the texture derives from it
};

/// A generated texture with its mip pyramid; immutable after construction, so one
/// texture is safely sampled from many threads.
class Texture {
 public:
  explicit Texture(const MaterialSpec& spec);

  /// Linear-light RGB albedo (0..1) at surface coordinates `uv` (metres from the face's
  /// lower-left corner) of a face of size `face_size` (metres), filtered for a pixel
  /// footprint of `footprint_m` metres on the surface (0: the finest level).
  Eigen::Vector3f sample(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size,
                         double footprint_m) const;

  /// The printed (sRGB 8-bit) colour at the finest level, nearest texel.
  Rgb albedo(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size) const;

  /// The finest level as a BGR 8-bit image (for tests and previews).
  const cv::Mat& image() const { return levels_.front(); }
  bool stretched() const { return stretch_; }

 private:
  /// Continuous texel coordinates at level 0 of surface point `uv`.
  Eigen::Vector2d texel(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size) const;

  std::vector<cv::Mat> levels_;  ///< CV_8UC3 sRGB (BGR order), level 0 finest
  bool stretch_ = false;         ///< poster: uv normalised to the face, clamped
  bool solid_ = false;
  Eigen::Vector3f solid_linear_ = Eigen::Vector3f::Zero();
  Rgb solid_rgb_;
  double texels_per_m_ = 1.0;
};

/// sRGB 8-bit value to linear light (0..1), the inverse of the camera's gamma 2.2.
float srgb_to_linear(std::uint8_t v);

}  // namespace patrol::sim
