#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

namespace patrol {

/// A range reading projected into an image (the paper's R_i without its colour, which is
/// read from the image at `px`): where it lands and its depth.
struct RangePixel {
  Eigen::Vector2d px;  ///< pixel coordinates (x right, y down), pixels
  double depth_m = 0;  ///< depth along the camera's optical axis (camera z), metres
};

/// How a depth is estimated at a pixel from the projected range readings (Sec. III-C).
enum class DepthInterpolation {
  kNearest,           ///< NR: the depth of the nearest projected reading
  kNaturalNeighbour,  ///< MLI: Sibson natural-neighbour weights A_i
  kPlic,              ///< PLIC: A_i weighted by colour similarity (docs/plic.md, our reading)
};

struct DepthInterpolationParams {
  DepthInterpolation method = DepthInterpolation::kPlic;
  /// A pixel has laser support only if its own Voronoi cell (the region it would steal
  /// when inserted among the readings) lies within this many pixels of it in x and y.
  /// Outside the readings' convex hull the cell is unbounded, across a gap in the scan it
  /// is large: both give no depth. Pixels.
  double max_support_radius_px = 24.0;
  /// Floor of the colour variance s_i^2 (per channel, 8-bit units squared), so that a
  /// uniform stolen area does not make the weight an infinitely sharp colour test.
  double colour_variance_floor = 16.0;
};

/// Interpolates depth at arbitrary pixels from sparse projected range readings, with the
/// colour image for PLIC. Construction indexes the readings; each query is local.
///
/// Natural neighbours are computed exactly: the query's Voronoi cell is clipped from the
/// half-planes of the readings in order of distance until no farther reading can cut it
/// (a reading farther than twice the cell's radius cannot), and the area stolen from
/// reading i is the part of that cell closer to i than to the other neighbours.
class DepthInterpolator {
 public:
  /// `bgr` (CV_8UC3) is needed for kPlic only and may be empty otherwise; readings outside
  /// it are kept (they still support pixels near the border).
  DepthInterpolator(std::vector<RangePixel> readings, cv::Mat bgr,
                    DepthInterpolationParams params = {});

  /// The depth at pixel `px` with the method of the params, or nullopt without support.
  std::optional<double> depth_at(const Eigen::Vector2d& px) const {
    return depth_at(px, params_.method);
  }
  std::optional<double> depth_at(const Eigen::Vector2d& px, DepthInterpolation method) const;

  /// One natural neighbour of a query: reading index and stolen area (pixels^2).
  struct Neighbour {
    int reading = -1;
    double area_px2 = 0.0;
    std::vector<Eigen::Vector2d> stolen;  ///< the stolen polygon, absolute pixels
  };
  /// The Sibson natural neighbours of `px` (empty without support); their areas sum to the
  /// area of px's Voronoi cell.
  std::vector<Neighbour> natural_neighbours(const Eigen::Vector2d& px) const;

  const std::vector<RangePixel>& readings() const { return readings_; }
  const DepthInterpolationParams& params() const { return params_; }

 private:
  std::vector<int> candidates_near(const Eigen::Vector2d& px, double radius) const;
  Eigen::Vector3d colour_at(const Eigen::Vector2d& px) const;
  double colour_variance(const std::vector<Eigen::Vector2d>& polygon) const;
  // The grid_ entry of bucket (gx, gy), both in range; widened before multiplying.
  std::size_t cell_index(int gx, int gy) const {
    return static_cast<std::size_t>(gy) * static_cast<std::size_t>(grid_w_) +
           static_cast<std::size_t>(gx);
  }

  std::vector<RangePixel> readings_;
  cv::Mat bgr_;
  DepthInterpolationParams params_;
  // Uniform bucket grid over the readings' bounding box, cell size = support radius.
  double grid_x0_ = 0.0;
  double grid_y0_ = 0.0;
  double grid_cell_ = 1.0;
  int grid_w_ = 0;
  int grid_h_ = 0;
  std::vector<std::vector<int>> grid_;
};

}  // namespace patrol
