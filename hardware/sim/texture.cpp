#include "hardware/sim/texture.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "hardware/sim/rng.hpp"

namespace patrol::sim {

namespace {

// The camera model's gamma; albedos are printed (sRGB-like) values.
constexpr double kGamma = 2.2;

const std::array<float, 256>& srgb_lut() {
  static const std::array<float, 256> lut = [] {
    std::array<float, 256> t{};
    for (std::size_t i = 0; i < t.size(); ++i) {
      t[i] = static_cast<float>(std::pow(static_cast<double>(i) / 255.0, kGamma));
    }
    return t;
  }();
  return lut;
}

int positive_mod(int a, int n) {
  const int m = a % n;
  return m < 0 ? m + n : m;
}

double smooth(double t) { return t * t * (3.0 - 2.0 * t); }

/// Periodic fractal value noise in [-1, 1] over a `w` x `h` texel sheet: octave k has
/// lattice cells of feature/2^k metres, rounded so that the sheet wraps seamlessly.
cv::Mat fractal_noise(int w, int h, double period_m, double feature_m, std::uint64_t seed) {
  cv::Mat out(h, w, CV_64F, cv::Scalar(0.0));
  double amplitude = 1.0;
  double total = 0.0;
  for (int k = 0; k < 5; ++k) {
    const double cell_m = feature_m / std::pow(2.0, k);
    const int nx = std::max(1, static_cast<int>(std::lround(period_m / cell_m)));
    const int ny = std::max(1, static_cast<int>(std::lround(period_m * h / w / cell_m)));
    if (nx > w / 2) break;  // finer than two texels: aliasing only
    std::vector<double> lattice(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny));
    for (std::size_t i = 0; i < lattice.size(); ++i) {
      lattice[i] = 2.0 * hash_unit(hash_coords(seed, static_cast<std::uint64_t>(k), i)) - 1.0;
    }
    const auto at = [&](int i, int j) {
      return lattice[static_cast<std::size_t>(positive_mod(j, ny)) * static_cast<std::size_t>(nx) +
                     static_cast<std::size_t>(positive_mod(i, nx))];
    };
    for (int y = 0; y < h; ++y) {
      const double gy = (y + 0.5) * ny / h;
      const int j = static_cast<int>(std::floor(gy));
      const double fy = smooth(gy - j);
      auto* row = out.ptr<double>(y);
      for (int x = 0; x < w; ++x) {
        const double gx = (x + 0.5) * nx / w;
        const int i = static_cast<int>(std::floor(gx));
        const double fx = smooth(gx - i);
        const double top = at(i, j) + fx * (at(i + 1, j) - at(i, j));
        const double bottom = at(i, j + 1) + fx * (at(i + 1, j + 1) - at(i, j + 1));
        row[x] += amplitude * (top + fy * (bottom - top));
      }
    }
    total += amplitude;
    amplitude *= 0.55;
  }
  if (total > 0.0) out /= total;
  return out;
}

cv::Vec3d as_vec(const Rgb& c) { return {c.b * 1.0, c.g * 1.0, c.r * 1.0}; }  // BGR

cv::Vec3b saturate(const cv::Vec3d& v) {
  return {cv::saturate_cast<std::uint8_t>(v[0]), cv::saturate_cast<std::uint8_t>(v[1]),
          cv::saturate_cast<std::uint8_t>(v[2])};
}

Rgb colour_or(const MaterialSpec& spec, std::size_t i, Rgb fallback) {
  return i < spec.colours.size() ? spec.colours[i] : fallback;
}

/// Small dark and light dots: corner-like blobs that SIFT picks up on plain surfaces.
void add_speckles(cv::Mat& img, const MaterialSpec& spec, Rng& rng) {
  const double area_m2 = spec.period_m * spec.period_m * img.rows / img.cols;
  const int count = static_cast<int>(spec.speckles_per_m2 * area_m2);
  for (int i = 0; i < count; ++i) {
    const cv::Point centre(rng.uniform_int(0, img.cols - 1), rng.uniform_int(0, img.rows - 1));
    const int radius =
        rng.uniform_int(1, std::max(1, static_cast<int>(spec.speckle_m * spec.texels_per_m)));
    // Half the dots darker, half lighter, by 0.6..1.3 (dark) or 0.5..1.2 (light) times the
    // speckle contrast: at the default 0.5, factors 0.35..0.7 and 1.25..1.6.
    const double k = spec.speckle_contrast;
    const double f =
        rng.uniform() < 0.5 ? 1.0 - k * rng.uniform(0.6, 1.3) : 1.0 + k * rng.uniform(0.5, 1.2);
    const cv::Vec3b base = img.at<cv::Vec3b>(centre);
    const cv::Vec3d c = cv::Vec3d(base[0], base[1], base[2]) * f;
    cv::circle(img, centre, radius, cv::Scalar(c[0], c[1], c[2]), cv::FILLED, cv::LINE_AA);
  }
}

cv::Mat make_noise(const MaterialSpec& spec, int w, int h) {
  const cv::Mat n1 = fractal_noise(w, h, spec.period_m, spec.feature_m, spec.seed);
  const bool accented = spec.colours.size() > 1;
  const cv::Mat n2 = accented
                         ? fractal_noise(w, h, spec.period_m, 2.0 * spec.feature_m, spec.seed + 7)
                         : cv::Mat();
  const cv::Vec3d base = as_vec(colour_or(spec, 0, Rgb{128, 128, 128}));
  const cv::Vec3d accent = as_vec(colour_or(spec, 1, Rgb{128, 128, 128}));
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      cv::Vec3d c = base;
      if (accented) {
        const double m = smooth(std::clamp(0.5 + 1.5 * n2.at<double>(y, x), 0.0, 1.0));
        c = base * (1.0 - m) + accent * m;
      }
      img.at<cv::Vec3b>(y, x) = saturate(c * (1.0 + spec.contrast * n1.at<double>(y, x)));
    }
  }
  return img;
}

cv::Mat make_checker(const MaterialSpec& spec, int w, int h) {
  const cv::Vec3b a = saturate(as_vec(colour_or(spec, 0, Rgb{30, 30, 30})));
  const cv::Vec3b b = saturate(as_vec(colour_or(spec, 1, Rgb{220, 220, 220})));
  cv::Mat img(h, w, CV_8UC3);
  const double square_px = spec.feature_m * spec.texels_per_m;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const auto i = static_cast<long>(std::floor((x + 0.5) / square_px));
      const auto j = static_cast<long>(std::floor((y + 0.5) / square_px));
      img.at<cv::Vec3b>(y, x) = ((i + j) % 2 == 0) ? a : b;
    }
  }
  return img;
}

cv::Mat make_tiles(const MaterialSpec& spec, int w, int h) {
  const cv::Vec3d tile = as_vec(colour_or(spec, 0, Rgb{190, 190, 185}));
  const cv::Vec3d grout = as_vec(colour_or(spec, 1, Rgb{90, 90, 90}));
  const cv::Mat fine = fractal_noise(w, h, spec.period_m, 0.25 * spec.feature_m, spec.seed + 3);
  const double tile_px = spec.feature_m * spec.texels_per_m;
  const double line_px = spec.line_m * spec.texels_per_m;
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double gx = (x + 0.5) / tile_px;
      const double gy = (y + 0.5) / tile_px;
      const auto i = static_cast<std::uint64_t>(std::floor(gx));
      const auto j = static_cast<std::uint64_t>(std::floor(gy));
      const double ex = (gx - std::floor(gx)) * tile_px;
      const double ey = (gy - std::floor(gy)) * tile_px;
      const bool on_grout = ex < line_px || ey < line_px;
      // Each tile its own shade and tint, so that no two tiles look alike (SIFT).
      const double shade = 2.0 * hash_unit(hash_coords(spec.seed, i, j)) - 1.0;
      const double tint = 2.0 * hash_unit(hash_coords(spec.seed + 1, i, j)) - 1.0;
      cv::Vec3d c = on_grout ? grout : tile * (1.0 + spec.contrast * shade);
      c[0] *= 1.0 + 0.3 * spec.contrast * tint;
      c *= 1.0 + 0.08 * fine.at<double>(y, x);
      img.at<cv::Vec3b>(y, x) = saturate(c);
    }
  }
  return img;
}

cv::Mat make_wood(const MaterialSpec& spec, int w, int h) {
  const cv::Vec3d light = as_vec(colour_or(spec, 0, Rgb{200, 160, 110}));
  const cv::Vec3d dark = as_vec(colour_or(spec, 1, Rgb{130, 90, 55}));
  // Grain runs along u: stretch the warp noise along x.
  const cv::Mat warp = fractal_noise(w, h, spec.period_m, 8.0 * spec.feature_m, spec.seed);
  const cv::Mat fine = fractal_noise(w, h, spec.period_m, 0.5 * spec.feature_m, spec.seed + 5);
  cv::Mat img(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double v_m = (y + 0.5) / spec.texels_per_m;
      const double rings = v_m / spec.feature_m + 3.0 * warp.at<double>(y, x);
      const double t = std::pow(rings - std::floor(rings), 3.0);
      cv::Vec3d c = light * (1.0 - t) + dark * t;
      c *= 1.0 + spec.contrast * 0.5 * fine.at<double>(y, x);
      img.at<cv::Vec3b>(y, x) = saturate(c);
    }
  }
  return img;
}

cv::Mat make_poster(const MaterialSpec& spec) {
  const int w = std::max(16, spec.width_px);
  const int h = std::max(16, spec.height_px);
  const Rgb bg = colour_or(spec, 0, Rgb{235, 235, 230});
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(bg.b, bg.g, bg.r));
  Rng rng(spec.seed);
  const auto palette_colour = [&]() {
    if (spec.colours.size() > 1) {
      const Rgb c = spec.colours[1 + static_cast<std::size_t>(rng.uniform_int(
                                         0, static_cast<int>(spec.colours.size()) - 2))];
      return cv::Scalar(c.b, c.g, c.r);
    }
    return cv::Scalar(rng.uniform(0, 230), rng.uniform(0, 230), rng.uniform(0, 230));
  };
  // Shapes first, text on top, as on a printed poster.
  for (int i = 0; i < spec.shapes; ++i) {
    const cv::Point p(rng.uniform_int(0, w - 1), rng.uniform_int(h / 5, h - 1));
    const int size = rng.uniform_int(w / 20 + 2, w / 5 + 3);
    const cv::Scalar c = palette_colour();
    switch (rng.uniform_int(0, 3)) {
      case 0:
        cv::circle(img, p, size, c, cv::FILLED, cv::LINE_AA);
        break;
      case 1:
        cv::rectangle(img, p, p + cv::Point(size, size * 2 / 3), c, cv::FILLED, cv::LINE_AA);
        break;
      case 2: {
        const std::vector<cv::Point> tri{p, p + cv::Point(size, size / 3),
                                         p + cv::Point(size / 4, size)};
        cv::fillConvexPoly(img, tri, c, cv::LINE_AA);
        break;
      }
      default:
        cv::line(img, p, p + cv::Point(size, rng.uniform_int(-size, size)), c, std::max(2, w / 100),
                 cv::LINE_AA);
        break;
    }
  }
  int y = h / 12;
  for (std::size_t i = 0; i < spec.text.size(); ++i) {
    // The first line is a headline; the others are body text.
    const double scale = (i == 0 ? 1.6 : 0.9) * w / 480.0;
    const int thickness =
        std::max(1, static_cast<int>(std::lround((i == 0 ? 3.0 : 2.0) * w / 480.0)));
    int baseline = 0;
    const cv::Size size =
        cv::getTextSize(spec.text[i], cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline);
    cv::putText(img, spec.text[i], cv::Point(std::max(4, (w - size.width) / 2), y + size.height),
                cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(20, 20, 20), thickness, cv::LINE_AA);
    y += size.height + baseline + h / 40;
  }
  cv::rectangle(img, cv::Point(0, 0), cv::Point(w - 1, h - 1), cv::Scalar(40, 40, 40),
                std::max(2, w / 120));
  return img;
}

}  // namespace

float srgb_to_linear(std::uint8_t v) { return srgb_lut()[v]; }

Texture::Texture(const MaterialSpec& spec) {
  if (spec.kind == TextureKind::solid) {
    solid_ = true;
    solid_rgb_ = colour_or(spec, 0, Rgb{128, 128, 128});
    solid_linear_ = {srgb_to_linear(solid_rgb_.r), srgb_to_linear(solid_rgb_.g),
                     srgb_to_linear(solid_rgb_.b)};
    levels_.emplace_back(1, 1, CV_8UC3, cv::Scalar(solid_rgb_.b, solid_rgb_.g, solid_rgb_.r));
    return;
  }
  cv::Mat img;
  if (spec.kind == TextureKind::poster) {
    stretch_ = true;
    img = make_poster(spec);
  } else {
    texels_per_m_ = spec.texels_per_m;
    const int w = std::max(4, static_cast<int>(std::lround(spec.period_m * spec.texels_per_m)));
    const int h = w;
    switch (spec.kind) {
      case TextureKind::noise:
        img = make_noise(spec, w, h);
        break;
      case TextureKind::checker:
        img = make_checker(spec, w, h);
        break;
      case TextureKind::tiles:
        img = make_tiles(spec, w, h);
        break;
      case TextureKind::wood:
        img = make_wood(spec, w, h);
        break;
      default:
        break;
    }
    if (spec.speckles_per_m2 > 0.0) {
      Rng rng(spec.seed + 11);
      add_speckles(img, spec, rng);
    }
  }
  // Mip pyramid: each level halves the resolution (area average), down to a few texels.
  levels_.push_back(img);
  while (levels_.back().cols > 4 && levels_.back().rows > 4) {
    cv::Mat half;
    cv::resize(levels_.back(), half, cv::Size(levels_.back().cols / 2, levels_.back().rows / 2), 0,
               0, cv::INTER_AREA);
    levels_.push_back(half);
  }
}

Eigen::Vector2d Texture::texel(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size) const {
  const cv::Mat& img = levels_.front();
  if (stretch_) {
    // Image row 0 is the top of the face (v = face height).
    return {uv.x() / std::max(face_size.x(), 1e-9) * img.cols,
            (1.0 - uv.y() / std::max(face_size.y(), 1e-9)) * img.rows};
  }
  return {uv.x() * texels_per_m_, img.rows - uv.y() * texels_per_m_};
}

Eigen::Vector3f Texture::sample(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size,
                                double footprint_m) const {
  if (solid_) return solid_linear_;
  // Mip level from the footprint in texels, so that distant surfaces average their
  // texture instead of aliasing (aliasing would differ between viewpoints and read as
  // colour change).
  const double per_m =
      stretch_ ? levels_.front().cols / std::max(face_size.x(), 1e-9) : texels_per_m_;
  const double footprint_texels = footprint_m * per_m;
  int level = 0;
  if (footprint_texels > 1.0) {
    level = std::min(static_cast<int>(levels_.size()) - 1,
                     static_cast<int>(std::lround(std::log2(footprint_texels))));
  }
  const cv::Mat& img = levels_[static_cast<std::size_t>(level)];
  const Eigen::Vector2d t0 = texel(uv, face_size);
  const double scale_x = static_cast<double>(img.cols) / levels_.front().cols;
  const double scale_y = static_cast<double>(img.rows) / levels_.front().rows;
  const double sx = t0.x() * scale_x - 0.5;
  const double sy = t0.y() * scale_y - 0.5;
  const int x0 = static_cast<int>(std::floor(sx));
  const int y0 = static_cast<int>(std::floor(sy));
  const auto fx = static_cast<float>(sx - x0);
  const auto fy = static_cast<float>(sy - y0);
  const auto index = [&](int i, int n) {
    return stretch_ ? std::clamp(i, 0, n - 1) : positive_mod(i, n);
  };
  const int xa = index(x0, img.cols);
  const int xb = index(x0 + 1, img.cols);
  const int ya = index(y0, img.rows);
  const int yb = index(y0 + 1, img.rows);
  const auto& lut = srgb_lut();
  const auto* row_a = img.ptr<cv::Vec3b>(ya);
  const auto* row_b = img.ptr<cv::Vec3b>(yb);
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    const float top = lut[row_a[xa][c]] + fx * (lut[row_a[xb][c]] - lut[row_a[xa][c]]);
    const float bottom = lut[row_b[xa][c]] + fx * (lut[row_b[xb][c]] - lut[row_b[xa][c]]);
    out[2 - c] = top + fy * (bottom - top);  // BGR to RGB
  }
  return out;
}

Rgb Texture::albedo(const Eigen::Vector2d& uv, const Eigen::Vector2d& face_size) const {
  if (solid_) return solid_rgb_;
  const cv::Mat& img = levels_.front();
  const Eigen::Vector2d t = texel(uv, face_size);
  const auto x = static_cast<int>(std::floor(t.x()));
  const auto y = static_cast<int>(std::floor(t.y()));
  const int xi = stretch_ ? std::clamp(x, 0, img.cols - 1) : positive_mod(x, img.cols);
  const int yi = stretch_ ? std::clamp(y, 0, img.rows - 1) : positive_mod(y, img.rows);
  const cv::Vec3b& c = img.at<cv::Vec3b>(yi, xi);
  return Rgb{c[2], c[1], c[0]};
}

}  // namespace patrol::sim
