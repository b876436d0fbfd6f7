// The one JSON form of a registration's verdict and evidence (the daemon's detections and
// patrolctl's reports both use it).
#include "storage/evidence_json.hpp"

#include <gtest/gtest.h>

namespace patrol::storage {
namespace {

TEST(EvidenceJson, EveryEvidenceFieldIsWrittenUnderItsName) {
  RegistrationEvidence e;
  e.similarity = 0.42;
  e.matches = 310;
  e.correspondences = 250;
  e.inliers = 180;
  e.inlier_rmse_m = 0.021;
  e.inlier_spread_m = 0.9;
  e.translation_std_m = 0.004;
  e.rotation_std_deg = 0.15;
  e.overlap = 0.73;
  e.ransac_iterations = 57;
  e.svd_iterations = 4;
  e.svd_converged = true;
  const nlohmann::json j = to_json(e);
  EXPECT_EQ(j.size(), 12U);  // nothing else, nothing missing
  EXPECT_DOUBLE_EQ(j["similarity"].get<double>(), 0.42);
  EXPECT_EQ(j["matches"], 310);
  EXPECT_EQ(j["correspondences"], 250);
  EXPECT_EQ(j["inliers"], 180);
  EXPECT_DOUBLE_EQ(j["rmse_m"].get<double>(), 0.021);
  EXPECT_DOUBLE_EQ(j["spread_m"].get<double>(), 0.9);
  EXPECT_DOUBLE_EQ(j["translation_std_m"].get<double>(), 0.004);
  EXPECT_DOUBLE_EQ(j["rotation_std_deg"].get<double>(), 0.15);
  EXPECT_DOUBLE_EQ(j["overlap"].get<double>(), 0.73);
  EXPECT_EQ(j["ransac_iterations"], 57);
  EXPECT_EQ(j["svd_iterations"], 4);
  EXPECT_EQ(j["svd_converged"], true);
}

TEST(EvidenceJson, AResultCarriesItsVerdictEvidenceAndPose) {
  RegistrationResult r;
  r.reference = 3;
  r.reference_id = "scan-12";
  r.trusted = false;
  r.reason = RegistrationFailure::kNoReference;
  r.explanation = "no reference scan is similar enough";
  r.evidence.inliers = 9;
  r.T_ref_current = planar_pose(1.0, -2.0, 0.5);
  const nlohmann::json j = to_json(r);
  EXPECT_EQ(j["reference_scan"], "scan-12");
  EXPECT_EQ(j["trusted"], false);
  EXPECT_EQ(j["reason"], std::string(to_string(RegistrationFailure::kNoReference)));
  EXPECT_EQ(j["explanation"], "no reference scan is similar enough");
  EXPECT_EQ(j["inliers"], 9);
  const auto& T = j["T_ref_current"];
  EXPECT_DOUBLE_EQ(T["translation_m"][0].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(T["translation_m"][1].get<double>(), -2.0);
  // Row-major 4 x 4: entry (0, 1) is -sin(yaw), (1, 0) sin(yaw); exact to rounding.
  EXPECT_NEAR(T["matrix_row_major"][1].get<double>(), -std::sin(0.5), 1e-15);
  EXPECT_NEAR(T["matrix_row_major"][4].get<double>(), std::sin(0.5), 1e-15);
  EXPECT_NEAR(T["quaternion_wxyz"][0].get<double>(), std::cos(0.25), 1e-15);

  r.reference.reset();
  EXPECT_TRUE(to_json(r)["reference_scan"].is_null());
}

TEST(EvidenceJson, PoseFromJsonInvertsPoseJsonExactlyAndRejectsMalformedPoses) {
  const Transform T = Eigen::Translation3d(1.5, -2.25, 0.125) *
                      Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, -0.3, 1.0).normalized());
  const auto back = pose_from_json(pose_json(T));
  ASSERT_TRUE(back);
  // JSON numbers round-trip a double exactly, so the pose does too.
  EXPECT_EQ((back->matrix() - T.matrix()).cwiseAbs().maxCoeff(), 0.0);

  EXPECT_FALSE(pose_from_json(nlohmann::json::array({1, 2, 3})));
  EXPECT_FALSE(pose_from_json({{"matrix_row_major", nlohmann::json::array({1, 0, 0})}}));
  nlohmann::json text = pose_json(T);
  text["matrix_row_major"][5] = "one";
  EXPECT_FALSE(pose_from_json(text));
}

}  // namespace
}  // namespace patrol::storage
