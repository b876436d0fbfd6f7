#include "core/detection/report.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>

#include "core/cloud/ply.hpp"
#include "tests/unit/core/detection/detection_scene.hpp"

namespace patrol {
namespace {

using namespace detection_test;

TEST(DifferenceCloud, PlyCarriesScalarFieldsAndTheDisappearedCrossings) {
  const ScanDetection& d = patrol().da;
  ASSERT_GT(d.disappeared_points.size(), 0U);
  const PointCloud cloud = difference_cloud(d);
  ASSERT_EQ(cloud.size(), d.cloud.size() + d.disappeared_points.size());
  std::stringstream ply;
  write_ply(ply, cloud);
  const std::string text = ply.str();
  const std::string header = text.substr(0, text.find("end_header"));
  for (const char* name : {"scalar_spatial", "scalar_colour", "scalar_label", "scalar_solid"}) {
    EXPECT_NE(header.find(std::string("property float ") + name), std::string::npos) << name;
  }
  const PointCloud back = read_ply(ply, "difference cloud");
  ASSERT_EQ(back.size(), cloud.size());
  const ScalarField* label = back.field("scalar_label");
  const ScalarField* spatial = back.field("scalar_spatial");
  ASSERT_NE(label, nullptr);
  ASSERT_NE(spatial, nullptr);
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    ASSERT_EQ(label->values[i], static_cast<float>(d.labels[i]));
  }
  for (std::size_t i = d.cloud.size(); i < back.size(); ++i) {
    EXPECT_EQ(label->values[i], static_cast<float>(PointLabel::kDisappeared));
    EXPECT_GE(spatial->values[i], static_cast<float>(DetectionParams{}.disappeared_min_fraction));
    EXPECT_TRUE(std::isnan(back.field("scalar_colour")->values[i]));
    EXPECT_EQ(back.colours[i], (Rgb{255, 0, 255}));
  }
  EXPECT_EQ(difference_cloud(d, false).size(), d.cloud.size());
}

TEST(RegionReport, JsonListsEveryRegionWithItsGeometryAndProvenance) {
  const std::vector<ScanDetection> scans{patrol().da, patrol().db};
  const FusionResult f = fuse_detections(scans);
  const nlohmann::json j = to_json(f);
  ASSERT_EQ(j["regions"].size(), f.regions.size());
  EXPECT_EQ(j["stats"]["transient"], f.stats.transient);
  for (std::size_t i = 0; i < f.regions.size(); ++i) {
    const nlohmann::json& r = j["regions"][i];
    EXPECT_EQ(r["kind"], std::string(to_string(f.regions[i].kind)));
    EXPECT_EQ(r["transient"], f.regions[i].transient);
    EXPECT_EQ(r["seen_by"].get<std::vector<std::string>>(), f.regions[i].seen_by);
    EXPECT_NEAR(r["centroid"][0].get<double>(), f.regions[i].centroid.x(), 1e-6);
    EXPECT_EQ(r["box"]["size"].size(), 3U);
    EXPECT_EQ(r["point_count"], f.regions[i].point_count);
    ASSERT_TRUE(r["current_crop"].is_object());
    EXPECT_EQ(r["current_crop"]["rect"][2], f.regions[i].current_crop.rect.width);
  }
  const nlohmann::json s = to_json(patrol().da);
  EXPECT_EQ(s["scan"], "A");
  EXPECT_EQ(s["labels"]["unknown"],
            patrol().da.stats.labels[static_cast<std::size_t>(PointLabel::kUnknown)]);
  EXPECT_EQ(s["regions"].size(), patrol().da.regions.size());
}

TEST(RegionReport, BoxJsonRoundTripsAndItsQuaternionIsItsRotation) {
  OrientedBox b;
  b.centre = {1.0F, -2.0F, 0.5F};
  b.axes = (Eigen::AngleAxisf(2.5F, Eigen::Vector3f::UnitZ()) *
            Eigen::AngleAxisf(-0.4F, Eigen::Vector3f::UnitY()))
               .toRotationMatrix();
  b.half_extents = {0.5F, 0.3F, 0.2F};
  const nlohmann::json j = to_json(b);
  const auto back = box_from_json(j);
  ASSERT_TRUE(back.has_value());
  // JSON text keeps a float's digits; the tolerance is a float's rounding.
  EXPECT_TRUE(back->centre.isApprox(b.centre, 1e-6F));
  EXPECT_TRUE(back->axes.isApprox(b.axes, 1e-6F));
  EXPECT_TRUE(back->half_extents.isApprox(b.half_extents, 1e-6F));
  const auto& q = j["quaternion_wxyz"];
  const Eigen::Quaternionf qj(q[0].get<float>(), q[1].get<float>(), q[2].get<float>(),
                              q[3].get<float>());
  EXPECT_GE(qj.w(), 0.0F);
  EXPECT_TRUE(qj.toRotationMatrix().isApprox(b.axes, 1e-5F));
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(j["rotation_row_major"][static_cast<std::size_t>(3 * r + c)].get<float>(),
                  b.axes(r, c), 1e-7F);
    }
  }
  // The older form (centre, axes, size) reads too; a reflection or a missing field does not.
  nlohmann::json old = {{"centre", j["centre"]}, {"axes", j["axes"]}, {"size", j["size"]}};
  ASSERT_TRUE(box_from_json(old).has_value());
  EXPECT_TRUE(box_from_json(old)->half_extents.isApprox(b.half_extents, 1e-6F));
  nlohmann::json mirrored = old;
  for (auto& v : mirrored["axes"][2]) v = -v.get<float>();
  EXPECT_FALSE(box_from_json(mirrored).has_value());
  old.erase("size");
  EXPECT_FALSE(box_from_json(old).has_value());
  EXPECT_FALSE(box_from_json(nlohmann::json::array()).has_value());
}

TEST(TopDownMap, DrawsTheModelPosesAndRegionsAtTheirPlaces) {
  const std::vector<ScanDetection> scans{patrol().da, patrol().db};
  const FusionResult f = fuse_detections(scans);
  const std::vector<Eigen::Vector3f> poses{patrol().da.origin, patrol().db.origin};
  MapParams p;
  const cv::Mat img = top_down_map(reference().ndt, f.regions, poses, p);
  // The room's model spans its 6.2 x 5.2 m shell (walls 0.1 m thick, cell-aligned to
  // 0.5 m: -0.5..6.5 x -0.5..5.5) plus 0.5 m margin: 8 x 7 m at 60 px/m.
  EXPECT_EQ(img.cols, 480);
  EXPECT_EQ(img.rows, 420);
  // Pixel of a model point: x right, y up, origin at (-1, -1).
  const auto px = [&](double x, double y) {
    return cv::Point(static_cast<int>((x + 1.0) * 60.0), static_cast<int>((6.0 - y) * 60.0));
  };
  // The floor is drawn in its (normalised) grey, not white.
  const cv::Vec3b floor = img.at<cv::Vec3b>(px(1.0, 1.0));
  EXPECT_NE(floor, cv::Vec3b(255, 255, 255));
  // Each region's outline passes through its box footprint: some pixel of its colour
  // lies within the footprint's bounding rectangle.
  const auto has_colour_near = [&](const ChangeRegion& r, const cv::Vec3b& c) {
    const Eigen::Vector3d reach =
        Eigen::Vector3d::Constant(static_cast<double>(r.box.half_extents.norm()));
    const Eigen::Vector3d lo = r.box.centre.cast<double>() - reach;
    const Eigen::Vector3d hi = r.box.centre.cast<double>() + reach;
    const cv::Rect rect(px(lo.x(), hi.y()), px(hi.x(), lo.y()));
    const cv::Mat roi = img(rect & cv::Rect(0, 0, img.cols, img.rows));
    for (int v = 0; v < roi.rows; ++v) {
      for (int u = 0; u < roi.cols; ++u) {
        if (roi.at<cv::Vec3b>(v, u) == c) return true;
      }
    }
    return false;
  };
  for (const ChangeRegion& r : f.regions) {
    const cv::Vec3b c = r.transient                          ? cv::Vec3b(150, 150, 150)
                        : r.kind == RegionKind::kAppeared    ? cv::Vec3b(0, 0, 230)
                        : r.kind == RegionKind::kDisappeared ? cv::Vec3b(230, 80, 0)
                                                             : cv::Vec3b(0, 150, 255);
    EXPECT_TRUE(has_colour_near(r, c)) << to_string(r.kind);
  }
}

}  // namespace
}  // namespace patrol
