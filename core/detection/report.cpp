#include "core/detection/report.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace patrol {
namespace {

using nlohmann::json;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

json vec(const Eigen::Vector3f& v) { return json::array({v.x(), v.y(), v.z()}); }

json crop_json(const ImageCrop& c) {
  if (c.empty()) return nullptr;
  return {{"scan", c.scan_id},
          {"image", c.image_index},
          {"rect", {c.rect.x, c.rect.y, c.rect.width, c.rect.height}},
          {"view_angle_deg", c.view_angle_deg}};
}

cv::Scalar kind_colour(const ChangeRegion& r) {
  if (r.transient) return {150, 150, 150};
  switch (r.kind) {
    case RegionKind::kAppeared:
      return {0, 0, 230};
    case RegionKind::kDisappeared:
      return {230, 80, 0};
    case RegionKind::kColour:
      return {0, 150, 255};
  }
  return {0, 0, 0};
}

}  // namespace

PointCloud difference_cloud(const ScanDetection& d, bool with_disappeared) {
  PointCloud out;
  out.positions = d.cloud.positions;
  out.colours = d.cloud.colours;
  out.colour_valid = d.cloud.colour_valid;
  for (const ScalarField& f : d.cloud.fields) {
    const bool ours = f.name.rfind("scalar_", 0) == 0;
    out.fields.push_back({ours ? f.name : "scalar_" + f.name, f.values});
  }
  if (!with_disappeared || d.disappeared_points.empty()) return out;
  const PointCloud& gone = d.disappeared_points;
  const bool coloured = out.has_colour();
  for (std::size_t i = 0; i < gone.size(); ++i) {
    out.positions.push_back(gone.positions[i]);
    if (coloured) {
      out.colours.push_back(Rgb{255, 0, 255});
      out.colour_valid.push_back(1);
    }
  }
  const ScalarField* score = gone.field(kSpatialScoreField);
  for (ScalarField& f : out.fields) {
    for (std::size_t i = 0; i < gone.size(); ++i) {
      float v = kNaN;
      if (f.name == kSpatialScoreField && score != nullptr) v = score->values[i];
      if (f.name == kLabelField) v = static_cast<float>(PointLabel::kDisappeared);
      f.values.push_back(v);
    }
  }
  return out;
}

json to_json(const OrientedBox& b) {
  json axes = json::array();
  for (int k = 0; k < 3; ++k) axes.push_back(vec(b.axes.col(k)));
  json rotation = json::array();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation.push_back(b.axes(r, c));
  }
  Eigen::Quaternionf q(b.axes);
  q.normalize();
  if (q.w() < 0.0F) q.coeffs() = -q.coeffs();  // one of the two spellings of a rotation
  return {{"centre", vec(b.centre)},        {"half_extents", vec(b.half_extents)},
          {"size", vec(b.size())},          {"axes", axes},
          {"rotation_row_major", rotation}, {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

std::optional<OrientedBox> box_from_json(const json& j) {
  const auto vector3 = [](const json& v) -> std::optional<Eigen::Vector3f> {
    if (!v.is_array() || v.size() != 3) return std::nullopt;
    Eigen::Vector3f out;
    for (std::size_t k = 0; k < 3; ++k) {
      if (!v[k].is_number()) return std::nullopt;
      out[static_cast<Eigen::Index>(k)] = v[k].get<float>();
    }
    return out;
  };
  if (!j.is_object()) return std::nullopt;
  OrientedBox b;
  const auto centre = vector3(j.value("centre", json()));
  if (!centre) return std::nullopt;
  b.centre = *centre;
  if (const auto h = vector3(j.value("half_extents", json()))) {
    b.half_extents = *h;
  } else if (const auto s = vector3(j.value("size", json()))) {
    b.half_extents = 0.5F * *s;
  } else {
    return std::nullopt;
  }
  const json axes = j.value("axes", json());
  if (!axes.is_array() || axes.size() != 3) return std::nullopt;
  for (std::size_t k = 0; k < 3; ++k) {
    const auto a = vector3(axes[k]);
    if (!a) return std::nullopt;
    b.axes.col(static_cast<Eigen::Index>(k)) = *a;
  }
  // Stored boxes are written by to_json from a rotation; anything else is not one.
  constexpr float kRotationTolerance = 1e-3F;  // float round trip through JSON text
  if (!(b.axes.transpose() * b.axes).isIdentity(kRotationTolerance) ||
      std::abs(b.axes.determinant() - 1.0F) > kRotationTolerance) {
    return std::nullopt;
  }
  return b;
}

json to_json(const ChangeRegion& r) {
  return {{"kind", std::string(to_string(r.kind))},
          {"centroid", vec(r.centroid)},
          {"box", to_json(r.box)},
          {"point_count", r.point_count},
          {"mean_score", r.mean_score},
          {"max_score", r.max_score},
          {"seen_by", r.seen_by},
          {"contradicted_by", r.contradicted_by},
          {"transient", r.transient},
          {"current_crop", crop_json(r.current_crop)},
          {"reference_crop", crop_json(r.reference_crop)}};
}

json to_json(const ScanDetection& d) {
  json labels = json::object();
  for (int l = 0; l < kPointLabelCount; ++l) {
    labels[std::string(to_string(static_cast<PointLabel>(l)))] =
        d.stats.labels[static_cast<std::size_t>(l)];
  }
  const DetectionStats& s = d.stats;
  json regions = json::array();
  for (const ChangeRegion& r : d.regions) regions.push_back(to_json(r));
  const Eigen::Matrix4d T = d.T_model_robot.matrix();
  json pose = json::array();
  for (int r = 0; r < 4; ++r) pose.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
  return {{"scan", d.scan_id},
          {"T_model_robot", pose},
          {"points", s.points},
          {"labels", labels},
          {"stats",
           {{"no_model", s.no_model},
            {"within_tolerance", s.within_tolerance},
            {"candidate_passes", s.candidate_passes},
            {"rejected_direction", s.rejected_direction},
            {"rejected_by_ndt", s.rejected_by_ndt},
            {"passed_voxels", s.passed_voxels},
            {"disappeared_voxels", s.disappeared_voxels},
            {"regions_dropped", s.regions_dropped},
            {"colours_tested", s.colours_tested},
            {"colours_vanished", s.colours_vanished},
            {"vanished_colour_points", s.vanished_colour_points},
            {"free_space_queries", s.free_space_queries},
            {"free_space_points", s.free_space_points}}},
          {"regions", regions}};
}

json to_json(const FusionResult& f) {
  json regions = json::array();
  for (const ChangeRegion& r : f.regions) regions.push_back(to_json(r));
  return {{"stats",
           {{"input_regions", f.stats.input_regions},
            {"regions", f.stats.regions},
            {"transient", f.stats.transient},
            {"confirmations", f.stats.confirmations},
            {"contradictions", f.stats.contradictions}}},
          {"regions", regions}};
}

cv::Mat top_down_map(const ColourNdt& model, std::span<const ChangeRegion> regions,
                     std::span<const Eigen::Vector3f> poses, const MapParams& params) {
  Eigen::AlignedBox2f extent;
  if (const auto b = model.bounds()) {
    extent.extend(b->min().head<2>());
    extent.extend(b->max().head<2>());
  }
  for (const Eigen::Vector3f& p : poses) extent.extend(p.head<2>());
  for (const ChangeRegion& r : regions) {
    for (const Eigen::Vector3f& c : r.box.corners()) extent.extend(c.head<2>());
  }
  if (extent.isEmpty()) extent.extend(Eigen::Vector2f::Zero());
  const Eigen::Vector2d lo =
      extent.min().cast<double>() - Eigen::Vector2d::Constant(params.margin_m);
  const Eigen::Vector2d span =
      extent.max().cast<double>() + Eigen::Vector2d::Constant(params.margin_m) - lo;
  const double scale = std::min(params.pixels_per_m, params.max_side_px / span.maxCoeff());
  const int width = std::max(1, static_cast<int>(std::ceil(span.x() * scale)));
  const int height = std::max(1, static_cast<int>(std::ceil(span.y() * scale)));
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  // x right, y up: row 0 is the largest y.
  const auto px = [&](const Eigen::Vector2f& pf) {
    const Eigen::Vector2d p = pf.cast<double>();
    return cv::Point2d((p.x() - lo.x()) * scale, (lo.y() + span.y() - p.y()) * scale);
  };

  // The model, lower Gaussians first so that furniture stays visible over the floor.
  const auto gaussians = model.gaussians();
  std::vector<std::size_t> order(gaussians.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return gaussians[a].mean.z() < gaussians[b].mean.z();
  });
  for (std::size_t i : order) {
    const NdtGaussian& g = gaussians[i];
    if (static_cast<double>(g.mean.z()) > params.max_height_m) continue;
    // The ellipse of the horizontal marginal at sqrt(6) sigma: a uniform square patch's
    // corners, so that neighbouring cells of a floor leave no gaps.
    const Eigen::Matrix2d cov = g.covariance.topLeftCorner<2, 2>().cast<double>();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
    const Eigen::Vector2d sigma = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
    const Eigen::Vector2d major = es.eigenvectors().col(1);
    const double angle = -std::atan2(major.y(), major.x()) * 180.0 / 3.14159265358979;
    const double k = std::sqrt(6.0);
    const cv::Size2d axes(std::max(1.0, k * sigma.y() * scale),
                          std::max(1.0, k * sigma.x() * scale));
    const cv::Scalar colour = g.has_colour() ? cv::Scalar(static_cast<double>(g.colour_mean.z()),
                                                          static_cast<double>(g.colour_mean.y()),
                                                          static_cast<double>(g.colour_mean.x()))
                                             : cv::Scalar(170, 170, 170);
    const cv::Point2d c = px(g.mean.head<2>());
    cv::ellipse(
        img,
        cv::RotatedRect(
            c, cv::Size2f(static_cast<float>(2 * axes.width), static_cast<float>(2 * axes.height)),
            static_cast<float>(angle)),
        colour, cv::FILLED, cv::LINE_AA);
  }

  for (std::size_t i = 0; i < poses.size(); ++i) {
    const cv::Point2d c = px(poses[i].head<2>());
    cv::circle(img, c, 5, cv::Scalar(40, 40, 40), cv::FILLED, cv::LINE_AA);
    cv::putText(img, std::to_string(i), c + cv::Point2d(6, -6), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
  }

  for (std::size_t i = 0; i < regions.size(); ++i) {
    const ChangeRegion& r = regions[i];
    std::vector<cv::Point2f> corners;
    for (const Eigen::Vector3f& c : r.box.corners()) {
      const cv::Point2d p = px(c.head<2>());
      corners.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    }
    std::vector<cv::Point2f> hull;
    cv::convexHull(corners, hull);
    std::vector<cv::Point> outline;
    outline.reserve(hull.size());
    for (const cv::Point2f& p : hull) outline.emplace_back(cvRound(p.x), cvRound(p.y));
    const cv::Scalar colour = kind_colour(r);
    cv::polylines(img, outline, true, colour, r.transient ? 1 : 2, cv::LINE_AA);
    const cv::Point2d label = px(r.centroid.head<2>());
    cv::putText(img, std::to_string(i), label + cv::Point2d(4, -4), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                colour, 1, cv::LINE_AA);
  }
  return img;
}

}  // namespace patrol
