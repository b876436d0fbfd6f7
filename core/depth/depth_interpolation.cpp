#include "core/depth/depth_interpolation.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <functional>
#include <limits>
#include <opencv2/core.hpp>
#include <utility>

namespace patrol {
namespace {

using Polygon = std::vector<Eigen::Vector2d>;

/// Sutherland-Hodgman clip of a convex polygon by the half-plane n . x <= c.
Polygon clip(const Polygon& poly, const Eigen::Vector2d& n, double c) {
  Polygon out;
  out.reserve(poly.size() + 1);
  const std::size_t m = poly.size();
  for (std::size_t k = 0; k < m; ++k) {
    const Eigen::Vector2d& a = poly[k];
    const Eigen::Vector2d& b = poly[(k + 1) % m];
    const double fa = n.dot(a) - c;
    const double fb = n.dot(b) - c;
    if (fa <= 0.0) out.push_back(a);
    if ((fa < 0.0 && fb > 0.0) || (fa > 0.0 && fb < 0.0)) {
      out.push_back(a + (b - a) * (fa / (fa - fb)));
    }
  }
  return out;
}

double area(const Polygon& poly) {
  double twice = 0.0;
  for (std::size_t k = 0; k < poly.size(); ++k) {
    const Eigen::Vector2d& a = poly[k];
    const Eigen::Vector2d& b = poly[(k + 1) % poly.size()];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  return 0.5 * std::abs(twice);
}

Eigen::Vector3d to_vector(const cv::Vec3b& c) {
  return {static_cast<double>(c[0]), static_cast<double>(c[1]), static_cast<double>(c[2])};
}

double max_radius(const Polygon& poly) {
  double r2 = 0.0;
  for (const auto& v : poly) r2 = std::max(r2, v.squaredNorm());
  return std::sqrt(r2);
}

}  // namespace

DepthInterpolator::DepthInterpolator(std::vector<RangePixel> readings, cv::Mat bgr,
                                     DepthInterpolationParams params)
    : readings_(std::move(readings)), bgr_(std::move(bgr)), params_(params) {
  assert(params_.max_support_radius_px > 0.0);
  assert(bgr_.empty() || bgr_.type() == CV_8UC3);
  if (readings_.empty()) return;
  double x1 = -std::numeric_limits<double>::infinity();
  double y1 = x1;
  grid_x0_ = grid_y0_ = std::numeric_limits<double>::infinity();
  for (const auto& r : readings_) {
    grid_x0_ = std::min(grid_x0_, r.px.x());
    grid_y0_ = std::min(grid_y0_, r.px.y());
    x1 = std::max(x1, r.px.x());
    y1 = std::max(y1, r.px.y());
  }
  grid_cell_ = params_.max_support_radius_px;
  grid_w_ = static_cast<int>((x1 - grid_x0_) / grid_cell_) + 1;
  grid_h_ = static_cast<int>((y1 - grid_y0_) / grid_cell_) + 1;
  grid_.assign(static_cast<std::size_t>(grid_w_) * static_cast<std::size_t>(grid_h_), {});
  for (std::size_t i = 0; i < readings_.size(); ++i) {
    const int gx = static_cast<int>((readings_[i].px.x() - grid_x0_) / grid_cell_);
    const int gy = static_cast<int>((readings_[i].px.y() - grid_y0_) / grid_cell_);
    grid_[cell_index(gx, gy)].push_back(static_cast<int>(i));
  }
}

std::vector<int> DepthInterpolator::candidates_near(const Eigen::Vector2d& px,
                                                    double radius) const {
  std::vector<int> out;
  if (grid_.empty()) return out;
  const auto cell_of = [&](double v, double v0, int n) {
    return std::clamp(static_cast<int>(std::floor((v - v0) / grid_cell_)), 0, n - 1);
  };
  const int gx0 = cell_of(px.x() - radius, grid_x0_, grid_w_);
  const int gx1 = cell_of(px.x() + radius, grid_x0_, grid_w_);
  const int gy0 = cell_of(px.y() - radius, grid_y0_, grid_h_);
  const int gy1 = cell_of(px.y() + radius, grid_y0_, grid_h_);
  const double r2 = radius * radius;
  for (int gy = gy0; gy <= gy1; ++gy) {
    for (int gx = gx0; gx <= gx1; ++gx) {
      for (const int i : grid_[cell_index(gx, gy)]) {
        if ((readings_[static_cast<std::size_t>(i)].px - px).squaredNorm() <= r2) {
          out.push_back(i);
        }
      }
    }
  }
  return out;
}

std::vector<DepthInterpolator::Neighbour> DepthInterpolator::natural_neighbours(
    const Eigen::Vector2d& px) const {
  const double R = params_.max_support_radius_px;
  // The query's cell starts as the support box; a reading farther than twice the largest
  // cell radius (at most R sqrt 2) cannot cut it, so that bounds the candidate search.
  const std::vector<int> cand = candidates_near(px, 2.0 * std::sqrt(2.0) * R + 1e-9);
  if (cand.empty()) return {};
  using Entry = std::pair<double, int>;  // squared distance, reading
  std::vector<Entry> heap;
  heap.reserve(cand.size());
  for (const int i : cand) {
    heap.emplace_back((readings_[static_cast<std::size_t>(i)].px - px).squaredNorm(), i);
  }
  std::make_heap(heap.begin(), heap.end(), std::greater<>());
  if (heap.front().first < 1e-18) {  // the pixel is a reading: it is its own neighbour
    return {Neighbour{heap.front().second, 1.0, {}}};
  }

  Polygon cell{{-R, -R}, {R, -R}, {R, R}, {-R, R}};  // relative to px
  std::vector<int> cutters;
  std::vector<Eigen::Vector2d> rel;  // cutters' positions relative to px
  while (!heap.empty()) {
    const double d = std::sqrt(heap.front().first);
    if (d > 2.0 * max_radius(cell)) break;  // nothing farther can reach the cell
    const int i = heap.front().second;
    std::pop_heap(heap.begin(), heap.end(), std::greater<>());
    heap.pop_back();
    const Eigen::Vector2d p = readings_[static_cast<std::size_t>(i)].px - px;
    // Points closer to px than to p: x . p <= |p|^2 / 2 (the perpendicular bisector).
    const double before = area(cell);
    Polygon next = clip(cell, p, 0.5 * p.squaredNorm());
    if (area(next) < before - 1e-12 * std::max(1.0, before)) {
      cell = std::move(next);
      cutters.push_back(i);
      rel.push_back(p);
    }
  }
  // A cell that still touches the support box is unbounded or too large: no support.
  const double edge = R * (1.0 - 1e-9);
  for (const auto& v : cell) {
    if (std::abs(v.x()) >= edge || std::abs(v.y()) >= edge) return {};
  }

  // Sibson: the area px steals from reading i is the part of its cell nearer to i than to
  // any other neighbour (inside px's cell only neighbours compete).
  std::vector<Neighbour> out;
  for (std::size_t a = 0; a < cutters.size(); ++a) {
    Polygon part = cell;
    for (std::size_t b = 0; b < cutters.size() && part.size() >= 3; ++b) {
      if (a == b) continue;
      // |x - p_a|^2 <= |x - p_b|^2  <=>  2 x . (p_b - p_a) <= |p_b|^2 - |p_a|^2
      part = clip(part, 2.0 * (rel[b] - rel[a]), rel[b].squaredNorm() - rel[a].squaredNorm());
    }
    if (part.size() < 3) continue;
    const double A = area(part);
    if (A <= 1e-12) continue;
    for (auto& v : part) v += px;
    out.push_back(Neighbour{cutters[a], A, std::move(part)});
  }
  return out;
}

Eigen::Vector3d DepthInterpolator::colour_at(const Eigen::Vector2d& px) const {
  const int x = std::clamp(static_cast<int>(std::lround(px.x())), 0, bgr_.cols - 1);
  const int y = std::clamp(static_cast<int>(std::lround(px.y())), 0, bgr_.rows - 1);
  const cv::Vec3b c = bgr_.at<cv::Vec3b>(y, x);
  return to_vector(c);
}

double DepthInterpolator::colour_variance(const std::vector<Eigen::Vector2d>& polygon) const {
  double x0 = polygon[0].x(), x1 = x0, y0 = polygon[0].y(), y1 = y0;
  for (const auto& v : polygon) {
    x0 = std::min(x0, v.x());
    x1 = std::max(x1, v.x());
    y0 = std::min(y0, v.y());
    y1 = std::max(y1, v.y());
  }
  const int ix0 = std::max(0, static_cast<int>(std::ceil(x0)));
  const int ix1 = std::min(bgr_.cols - 1, static_cast<int>(std::floor(x1)));
  const int iy0 = std::max(0, static_cast<int>(std::ceil(y0)));
  const int iy1 = std::min(bgr_.rows - 1, static_cast<int>(std::floor(y1)));
  // The clipped polygons keep the box's orientation, so "inside" is one sign of the cross.
  const auto inside = [&](const Eigen::Vector2d& p) {
    for (std::size_t k = 0; k < polygon.size(); ++k) {
      const Eigen::Vector2d e = polygon[(k + 1) % polygon.size()] - polygon[k];
      const Eigen::Vector2d w = p - polygon[k];
      if (e.x() * w.y() - e.y() * w.x() < -1e-9) return false;
    }
    return true;
  };
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Vector3d sum2 = Eigen::Vector3d::Zero();
  int n = 0;
  for (int y = iy0; y <= iy1; ++y) {
    for (int x = ix0; x <= ix1; ++x) {
      if (!inside({double(x), double(y)})) continue;
      const cv::Vec3b c = bgr_.at<cv::Vec3b>(y, x);
      const Eigen::Vector3d v = to_vector(c);
      sum += v;
      sum2 += v.cwiseProduct(v);
      ++n;
    }
  }
  if (n < 2) return params_.colour_variance_floor;
  const Eigen::Vector3d mean = sum / n;
  const Eigen::Vector3d var = sum2 / n - mean.cwiseProduct(mean);
  return std::max(params_.colour_variance_floor, var.mean());
}

std::optional<double> DepthInterpolator::depth_at(const Eigen::Vector2d& px,
                                                  DepthInterpolation method) const {
  assert(method != DepthInterpolation::kPlic || !bgr_.empty());
  const std::vector<Neighbour> nn = natural_neighbours(px);
  if (nn.empty()) return std::nullopt;
  const auto depth_of = [&](const Neighbour& n) {
    return readings_[static_cast<std::size_t>(n.reading)].depth_m;
  };
  if (nn.size() == 1) return depth_of(nn[0]);

  switch (method) {
    case DepthInterpolation::kNearest: {
      // NR: the nearest reading is always a natural neighbour.
      const auto nearest =
          std::min_element(nn.begin(), nn.end(), [&](const auto& a, const auto& b) {
            return (readings_[static_cast<std::size_t>(a.reading)].px - px).squaredNorm() <
                   (readings_[static_cast<std::size_t>(b.reading)].px - px).squaredNorm();
          });
      return depth_of(*nearest);
    }
    case DepthInterpolation::kNaturalNeighbour: {
      // MLI: r = sum(A_i r_i) / sum(A_i) (Sibson).
      double wsum = 0.0, rsum = 0.0;
      for (const auto& n : nn) {
        wsum += n.area_px2;
        rsum += n.area_px2 * depth_of(n);
      }
      return rsum / wsum;
    }
    case DepthInterpolation::kPlic: {
      // PLIC (our reading, docs/plic.md): W_i = A_i exp(-|C - C_i|^2 / (2 s_i^2)), with
      // s_i^2 the colour variance inside A_i; weights in log form so none underflows.
      const Eigen::Vector3d C = colour_at(px);
      std::vector<double> logw;
      logw.reserve(nn.size());
      for (const auto& n : nn) {
        const Eigen::Vector3d Ci = colour_at(readings_[static_cast<std::size_t>(n.reading)].px);
        const double s2 = colour_variance(n.stolen);
        logw.push_back(std::log(n.area_px2) - (C - Ci).squaredNorm() / (2.0 * s2));
      }
      const double top = *std::max_element(logw.begin(), logw.end());
      double wsum = 0.0, rsum = 0.0;
      for (std::size_t k = 0; k < nn.size(); ++k) {
        const double w = std::exp(logw[k] - top);
        wsum += w;
        rsum += w * depth_of(nn[k]);
      }
      return rsum / wsum;
    }
  }
  return std::nullopt;
}

}  // namespace patrol
