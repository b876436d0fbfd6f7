#include "core/scan/scan_serialisation.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <string>

#include "core/serialisation/byte_io.hpp"

namespace patrol {
namespace {

Transform pose(double x, double yaw) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, -0.5 * x, 0.25);
  return T;
}

/// A laser scan with two images, colours, a ground-truth field, and an RGB-D depth image.
Scan sample_scan() {
  Scan s;
  s.id = "stop-07";
  s.sensor_origin = {0.1, 0.0, 1.2};
  s.T_odom_robot = pose(2.0, 0.3);
  s.T_world_robot_true = pose(2.05, 0.31);
  cv::RNG rng(7);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3f p(rng.uniform(-5.F, 5.F), rng.uniform(-5.F, 5.F), rng.uniform(0.F, 3.F));
    s.points.push_back(p, Rgb{static_cast<std::uint8_t>(i), 80, 200}, i % 7 != 0);
  }
  ScalarField& ids = s.points.add_field("object_id");
  for (std::size_t i = 0; i < ids.values.size(); ++i) ids.values[i] = static_cast<float>(i % 5);
  for (int k = 0; k < 2; ++k) {
    ScanImage im;
    im.camera = PinholeCamera{500.0, 501.0, 159.5, 119.5, 320, 240};
    im.T_robot_camera = pose(0.1 * k, 0.5 * k);
    im.stamp_s = 10.0 + k;
    im.bgr.create(240, 320, CV_8UC3);
    rng.fill(im.bgr, cv::RNG::UNIFORM, 0, 256);  // noise: the worst case for PNG, still exact
    if (k == 1) {
      im.depth_m.create(240, 320, CV_32F);
      rng.fill(im.depth_m, cv::RNG::UNIFORM, 0.0, 8.0);
    }
    s.images.push_back(std::move(im));
  }
  return s;
}

std::string error_of(std::span<const std::uint8_t> bytes) {
  try {
    deserialise_scan(bytes);
  } catch (const ScanFormatError& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ScanSerialisation, RoundTripIsExact) {
  const Scan s = sample_scan();
  const std::vector<std::uint8_t> bytes = serialise_scan(s);
  const Scan back = deserialise_scan(bytes);
  EXPECT_EQ(serialise_scan(back), bytes);
  EXPECT_EQ(back.id, s.id);
  EXPECT_EQ(back.sensor_origin, s.sensor_origin);
  EXPECT_TRUE(back.T_odom_robot.isApprox(s.T_odom_robot, 0.0));
  ASSERT_TRUE(back.T_world_robot_true);
  EXPECT_TRUE(back.T_world_robot_true->isApprox(*s.T_world_robot_true, 0.0));
  EXPECT_EQ(back.points.positions, s.points.positions);
  EXPECT_EQ(back.points.colours, s.points.colours);
  EXPECT_EQ(back.points.colour_valid, s.points.colour_valid);
  ASSERT_NE(back.points.field("object_id"), nullptr);
  EXPECT_EQ(back.points.field("object_id")->values, s.points.field("object_id")->values);
  ASSERT_EQ(back.images.size(), 2U);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(cv::norm(back.images[k].bgr, s.images[k].bgr, cv::NORM_INF), 0.0);
    EXPECT_EQ(back.images[k].camera.fy, 501.0);
    EXPECT_EQ(back.images[k].stamp_s, s.images[k].stamp_s);
    EXPECT_TRUE(back.images[k].T_robot_camera.isApprox(s.images[k].T_robot_camera, 0.0));
  }
  EXPECT_TRUE(back.images[0].depth_m.empty());
  EXPECT_EQ(cv::norm(back.images[1].depth_m, s.images[1].depth_m, cv::NORM_INF), 0.0);
}

TEST(ScanSerialisation, AScanWithoutImagesOrColourRoundTrips) {
  Scan s;
  s.id = "bare";
  s.points.push_back(Eigen::Vector3f(1.F, 2.F, 3.F));
  const Scan back = deserialise_scan(serialise_scan(s));
  EXPECT_EQ(back.points.positions, s.points.positions);
  EXPECT_FALSE(back.points.has_colour());
  EXPECT_FALSE(back.T_world_robot_true);
  EXPECT_TRUE(back.images.empty());
}

TEST(ScanSerialisation, DamagedBytesAreRefusedWithTheProblemNamed) {
  const std::vector<std::uint8_t> good = serialise_scan(sample_scan());
  EXPECT_NE(error_of(std::span(good).first(12)).find("shorter than the 20-byte header"),
            std::string::npos);
  EXPECT_NE(error_of(std::span(good).first(good.size() - 1)).find("announced"), std::string::npos);
  std::vector<std::uint8_t> b = good;
  b[1] = 'X';
  EXPECT_NE(error_of(b).find("do not start with \"PSCN\""), std::string::npos);
  b = good;
  b[4] = 9;
  EXPECT_NE(error_of(b).find("format version 9"), std::string::npos);
  b = good;
  b[good.size() / 2] ^= 0x40U;
  EXPECT_NE(error_of(b).find("CRC-32 mismatch"), std::string::npos);

  // A payload that passes the checksum but lies about its point count.
  b = good;
  const std::size_t id_end = 20 + 4 + 7;                      // header, id length, "stop-07"
  const std::size_t count_at = id_end + 3 * 8 + 96 + 1 + 96;  // origin, odometry, flag, truth
  b[count_at + 6] = 0x7F;
  ByteWriter crc;
  crc.u32(crc32(std::span(b).subspan(20)));
  std::copy(crc.bytes.begin(), crc.bytes.end(), b.begin() + 16);
  EXPECT_NE(error_of(b).find("cloud: point count exceeds the payload"), std::string::npos)
      << error_of(b);
}

}  // namespace
}  // namespace patrol
