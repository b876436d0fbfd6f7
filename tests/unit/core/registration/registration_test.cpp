#include "core/registration/registration.hpp"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "core/features/scan_features.hpp"
#include "core/registration/similarity_index.hpp"
#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

Scan blank_scan(int w, int h) {
  Scan s;
  s.id = "blank";
  ScanImage im;
  im.camera = testdata::living_room_camera();
  im.camera.width = w;
  im.camera.height = h;
  im.bgr = cv::Mat(h, w, CV_8UC3, cv::Scalar(128, 128, 128));
  im.depth_m = cv::Mat(h, w, CV_32F, cv::Scalar(2.0F));
  for (int y = 0; y < h; y += 8) {
    for (int x = 0; x < w; x += 8) s.points.push_back(im.camera.unproject(x, y, 2.0).cast<float>());
  }
  s.images.push_back(im);
  return s;
}

TEST(ScanValidation, BadInputGetsATypedError) {
  Scan s = blank_scan(640, 480);
  const auto problem = [](const Scan& scan) {
    try {
      extract_features(scan);
    } catch (const InvalidScanError& e) {
      EXPECT_NE(std::string(e.what()).find("scan 'blank'"), std::string::npos);
      return std::optional(e.problem());
    }
    return std::optional<ScanInputProblem>();
  };
  EXPECT_EQ(problem(s), std::nullopt);
  Scan no_images = s;
  no_images.images.clear();
  EXPECT_EQ(problem(no_images), ScanInputProblem::kNoImages);
  Scan no_points = s;
  no_points.points = PointCloud();
  EXPECT_EQ(problem(no_points), ScanInputProblem::kNoPoints);
  Scan wrong_size = s;
  wrong_size.images[0].camera.width = 1280;
  EXPECT_EQ(problem(wrong_size), ScanInputProblem::kImageSizeMismatch);
  Scan wrong_depth = s;
  wrong_depth.images[0].depth_m = cv::Mat(240, 320, CV_32F, cv::Scalar(1.0F));
  EXPECT_EQ(problem(wrong_depth), ScanInputProblem::kImageSizeMismatch);
  Scan grey = s;
  cv::cvtColor(s.images[0].bgr, grey.images[0].bgr, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(problem(grey), ScanInputProblem::kBadImageType);
}

TEST(Registration, BlankOrUnrelatedSceneIsNotTrusted) {
  const Scan room = testdata::living_room_frame(4);
  const ReferenceScan ref{extract_features(room), room.points};
  // A blank wall has no features at all.
  const Scan blank = blank_scan(640, 480);
  const ScanFeatures fb = extract_features(blank);
  EXPECT_EQ(fb.size(), 0U);
  const RegistrationResult rb = register_pair(fb, blank.points, ref);
  EXPECT_FALSE(rb.trusted);
  EXPECT_EQ(rb.reason, RegistrationFailure::kTooFewMatches);
  // An unrelated textured scene: random blobs (plenty of SIFT keypoints, none of the room).
  Scan noise = blank_scan(640, 480);
  cv::RNG rng(11);
  for (int k = 0; k < 400; ++k) {
    cv::circle(noise.images[0].bgr, {rng.uniform(0, 640), rng.uniform(0, 480)}, rng.uniform(3, 25),
               cv::Scalar(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255)), -1);
  }
  const ScanFeatures fn = extract_features(noise);
  EXPECT_GT(fn.size(), 300U);
  const RegistrationResult rn = register_pair(fn, noise.points, ref);
  EXPECT_FALSE(rn.trusted) << rn.explanation;
  EXPECT_NE(rn.reason, RegistrationFailure::kNone);
  EXPECT_FALSE(rn.explanation.empty());
  // No reference at all.
  const SimilarityIndex empty(std::span<const cv::Mat>{});
  const RegistrationResult r0 = register_to_references(fn, noise.points, {}, empty);
  EXPECT_EQ(r0.reason, RegistrationFailure::kNoReference);
}

TEST(Registration, PairwiseFromAnOdometryPriorAsInTheTour) {
  // Sec. III-B end: in the tour each scan is registered to the previous from odometry.
  // The prior: the reference pose of frame 5 in frame 4, off by 15 cm and 3 degrees.
  FeatureParams fp;
  fp.contrast_threshold = 0.02;  // 640x480 frames, see living_room_registration_test
  const Scan a = testdata::living_room_frame(5), b = testdata::living_room_frame(4);
  const ScanFeatures fa = extract_features(a, fp);
  const ReferenceScan ref{extract_features(b, fp), b.points};
  const auto poses = testdata::living_room_poses();
  const Transform T_true = poses[3].inverse() * poses[4];
  Transform prior = T_true;
  prior.translation() += Eigen::Vector3d(0.1, 0.0, -0.11);
  prior.linear() = prior.linear() * Eigen::AngleAxisd(0.052, Eigen::Vector3d::UnitY()).matrix();
  for (const PoseEstimator est :
       {PoseEstimator::kTrimmedSvd, PoseEstimator::kRansacThenTrimmedSvd}) {
    RegistrationParams params;
    params.estimator = est;
    const RegistrationResult r = register_pair(fa, a.points, ref, params, prior);
    const Transform E = T_true.inverse() * r.T_ref_current;
    const double dr = Eigen::AngleAxisd(E.linear()).angle() * 180.0 / M_PI;
    std::printf("from prior, %s: %s, %.3f m %.2f deg (%s)\n",
                est == PoseEstimator::kTrimmedSvd ? "trimmed SVD" : "RANSAC + trimmed SVD",
                r.trusted ? "trusted" : "NOT trusted", E.translation().norm(), dr,
                r.explanation.c_str());
    EXPECT_TRUE(r.trusted) << r.explanation;
    // The reference poses are good to ~10 cm / 2 deg (README); the result must be within.
    EXPECT_LT(E.translation().norm(), 0.10);
    EXPECT_LT(dr, 2.0);
    EXPECT_TRUE(r.evidence.svd_converged);
  }
}

TEST(SimilarityIndex, PicksTheRightScanAmongMany) {
  // 300 reference scans of 150 random SIFT-like descriptors each (non-negative, unit norm
  // x 512 as SIFT's); the query is scan 137 seen again: 60% of its descriptors with
  // noise of 15% of their norm, plus 100 unrelated ones.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0F, 1.0F);
  std::normal_distribution<float> g(0.0F, 1.0F);
  const auto random_desc = [&](int n) {
    cv::Mat d(n, 128, CV_32F);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < 128; ++j) d.at<float>(i, j) = u(rng);
      cv::normalize(d.row(i), d.row(i), 512.0);
    }
    return d;
  };
  std::vector<cv::Mat> refs;
  for (int s = 0; s < 300; ++s) refs.push_back(random_desc(150));
  cv::Mat query;
  for (int i = 0; i < 90; ++i) {
    cv::Mat row = refs[137].row(i).clone();
    for (int j = 0; j < 128; ++j)
      row.at<float>(0, j) += 0.15F * 512.0F / std::sqrt(128.0F) * g(rng);
    query.push_back(row);
  }
  query.push_back(random_desc(100));
  const SimilarityIndex index(refs);
  const auto ranked = index.rank(query);
  ASSERT_FALSE(ranked.empty());
  EXPECT_EQ(ranked.front().reference, 137U);
  // Most of the 90 true pairs pass the 0.6 ratio at this noise, almost no random one.
  EXPECT_GT(ranked.front().matches, 60U);
  EXPECT_NEAR(ranked.front().similarity,
              static_cast<double>(ranked.front().matches) / (0.5 * (190 + 150)), 1e-12);
  if (ranked.size() > 1) {
    EXPECT_LT(ranked[1].matches, 5U);
  }
  // Deterministic: a second index over the same data gives the same shortlist.
  const SimilarityIndex again(refs);
  const auto s1 = index.shortlist(query), s2 = again.shortlist(query);
  ASSERT_EQ(s1.size(), s2.size());
  for (std::size_t k = 0; k < s1.size(); ++k) {
    EXPECT_EQ(s1[k].reference, s2[k].reference);
    EXPECT_EQ(s1[k].votes, s2[k].votes);
  }
}

}  // namespace
}  // namespace patrol
