#include "core/model/model_builder.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>

#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

// The living-room frames are 640x480: SIFT's default contrast threshold, tuned by Lowe on
// larger images, leaves few keypoints; the registration tests use the same setting.
ModelBuildParams living_room_params() {
  ModelBuildParams p;
  p.features.contrast_threshold = 0.02;
  return p;
}

/// Living-room frame `n` as a tour scan: the reference pose is both its "truth" (good to
/// ~10 cm / 2 deg, README) and, moved by `odometry_error`, its odometry.
Scan tour_scan(int n, const Transform& odometry_error = Transform::Identity()) {
  Scan s = testdata::living_room_frame(n);
  const Transform T_world = testdata::living_room_poses()[static_cast<std::size_t>(n - 1)];
  s.T_world_robot_true = T_world;
  s.T_odom_robot = T_world * odometry_error;
  return s;
}

Transform offset(double x, double y, double z, double yaw_deg) {
  Transform T = Transform::Identity();
  T.translation() = Eigen::Vector3d(x, y, z);
  T.linear() = Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitY()).matrix();
  return T;
}

/// The model of frames 4 and 5, frame 5's odometry 15 cm and 3 degrees off.
const ReferenceModel& model_45() {
  static const ReferenceModel m = [] {
    ReferenceModelBuilder b(living_room_params());
    b.add(tour_scan(4));
    b.add(tour_scan(5, offset(0.1, 0.0, -0.11, 3.0)));
    return b.finish();
  }();
  return m;
}

TEST(ModelBuilder, FirstScanDefinesTheFrameAndATrustedStepReplacesOdometry) {
  ReferenceModelBuilder b(living_room_params());
  const TourStep s0 = b.add(tour_scan(4));
  EXPECT_EQ(s0.info.placement, TourPlacement::kFirst);
  EXPECT_TRUE(s0.info.T_model_robot.isApprox(tour_scan(4).T_odom_robot));
  const Transform odo_error = offset(0.1, 0.0, -0.11, 3.0);
  const TourStep s1 = b.add(tour_scan(5, odo_error));
  std::printf("4 -> 5: %s (%s), odometry off by %.3f m %.2f deg\n",
              s1.registration.trusted ? "trusted" : "not trusted",
              s1.registration.explanation.c_str(), s1.info.odometry_disagreement.translation_m,
              s1.info.odometry_disagreement.rotation_deg);
  ASSERT_EQ(s1.info.placement, TourPlacement::kRegistered) << s1.registration.explanation;
  EXPECT_EQ(s1.registration.reference, 0U);
  // The registration sees the odometry error: 15 cm / 3 deg, give or take the reference
  // poses' own ~10 cm / 2 deg.
  EXPECT_NEAR(s1.info.odometry_disagreement.translation_m, 0.149, 0.10);
  EXPECT_NEAR(s1.info.odometry_disagreement.rotation_deg, 3.0, 2.0);
  const ReferenceModel m = b.finish();
  ASSERT_EQ(m.size(), 2U);
  EXPECT_FALSE(m.ndt().empty());
  const TourDrift d = tour_drift(m.info());
  ASSERT_TRUE(d.first_to_last);
  std::printf("drift 4 -> 5: %.3f m %.2f deg\n", d.first_to_last->translation_m,
              d.first_to_last->rotation_deg);
  // Against poses good to ~10 cm / 2 deg, the chained pose must be within that.
  EXPECT_LT(d.first_to_last->translation_m, 0.10);
  EXPECT_LT(d.first_to_last->rotation_deg, 2.0);
  EXPECT_DOUBLE_EQ(d.per_scan[0]->translation_m, 0.0);
  // The kept cloud is the scan reduced to 2 cm voxels, the NDT holds all points.
  EXPECT_LT(m.scans()[1].points.size(), tour_scan(5).points.size());
  EXPECT_GT(m.scans()[1].points.size(), 1000U);
}

TEST(ModelBuilder, UntrustedStepChainsOdometryAndSaysSo) {
  ReferenceModelBuilder b(living_room_params());
  b.add(tour_scan(4));
  // A featureless scan (a grey wall) cannot be registered: its odometry pose is chained.
  Scan blank = tour_scan(5, offset(0.3, 0.0, 0.2, 5.0));
  blank.images[0].bgr.setTo(cv::Scalar(128, 128, 128));
  const TourStep s = b.add(blank);
  EXPECT_FALSE(s.registration.trusted);
  EXPECT_EQ(s.registration.reason, RegistrationFailure::kTooFewMatches);
  EXPECT_EQ(s.info.placement, TourPlacement::kOdometry);
  EXPECT_TRUE(s.info.T_model_robot.isApprox(blank.T_odom_robot, 1e-12));
}

TEST(ModelBuilder, BadScanGetsATypedError) {
  ReferenceModelBuilder b(living_room_params());
  Scan s = tour_scan(4);
  s.images.clear();
  try {
    b.add(s);
    FAIL() << "a scan without images was accepted";
  } catch (const InvalidScanError& e) {
    EXPECT_EQ(e.problem(), ScanInputProblem::kNoImages);
  }
  EXPECT_EQ(b.size(), 0U);
}

TEST(ReferenceModel, PatrolScanIsRegisteredIntoTheModelFrame) {
  const ReferenceModel& m = model_45();
  FeatureParams fp = m.settings().features;
  const Scan cur = tour_scan(3);
  const ModelRegistration r = register_to_model(extract_features(cur, fp), cur.points, m);
  ASSERT_TRUE(r.registration.trusted) << r.registration.explanation;
  ASSERT_TRUE(r.registration.reference);
  const auto e = registration_errors(m, r, cur.T_world_robot_true);
  ASSERT_TRUE(e);
  ASSERT_TRUE(e->in_model);
  std::printf("3 -> model of 4, 5: reference %zu, %.3f m %.2f deg; in the model %.3f m %.2f deg\n",
              *r.registration.reference, e->relative.translation_m, e->relative.rotation_deg,
              e->in_model->translation_m, e->in_model->rotation_deg);
  // Reference poses good to ~10 cm / 2 deg (README).
  EXPECT_LT(e->relative.translation_m, 0.10);
  EXPECT_LT(e->relative.rotation_deg, 2.0);
  EXPECT_LT(e->in_model->translation_m, 0.10);
  EXPECT_LT(e->in_model->rotation_deg, 2.0);
  // T_model_robot is the chosen scan's pose composed with the registration.
  EXPECT_TRUE(r.T_model_robot.isApprox(m.info(*r.registration.reference).T_model_robot *
                                       r.registration.T_ref_current));
}

TEST(ReferenceModel, BlankScanIsLocalisationFailed) {
  const ReferenceModel& m = model_45();
  Scan blank = tour_scan(3);
  blank.images[0].bgr.setTo(cv::Scalar(90, 90, 90));
  const ModelRegistration r =
      register_to_model(extract_features(blank, m.settings().features), blank.points, m);
  EXPECT_FALSE(r.registration.trusted);
  EXPECT_NE(r.registration.reason, RegistrationFailure::kNone);
  EXPECT_FALSE(r.registration.explanation.empty());
}

TEST(TourDrift, ComparesEachPoseRelativeToTheFirst) {
  // Model poses = true poses in another frame, the last one 4 cm and 1 degree off.
  const Transform T_model_world = offset(5.0, -2.0, 1.0, 40.0);
  std::vector<ModelScanInfo> info(3);
  for (int k = 0; k < 3; ++k) {
    info[static_cast<std::size_t>(k)].T_world_robot_true = offset(k * 1.0, 0.0, 0.5 * k, 10.0 * k);
    info[static_cast<std::size_t>(k)].T_model_robot =
        T_model_world * *info[static_cast<std::size_t>(k)].T_world_robot_true;
  }
  info[2].T_model_robot = info[2].T_model_robot * offset(0.04, 0.0, 0.0, 1.0);
  const TourDrift d = tour_drift(info);
  ASSERT_EQ(d.per_scan.size(), 3U);
  EXPECT_NEAR(d.per_scan[1]->translation_m, 0.0, 1e-9);
  EXPECT_NEAR(d.first_to_last->translation_m, 0.04, 1e-9);
  EXPECT_NEAR(d.first_to_last->rotation_deg, 1.0, 1e-9);
  EXPECT_NEAR(d.worst.translation_m, 0.04, 1e-9);
  info[1].T_world_robot_true.reset();
  EXPECT_FALSE(tour_drift(info).per_scan[1]);
}

}  // namespace
}  // namespace patrol
