#include "core/model/model_serialisation.hpp"

#include <gtest/gtest.h>

#include "core/model/model_builder.hpp"
#include "core/serialisation/byte_io.hpp"
#include "tests/unit/core/testdata/living_room.hpp"

namespace patrol {
namespace {

const ReferenceModel& model() {
  static const ReferenceModel m = [] {
    ModelBuildParams p;
    p.features.contrast_threshold = 0.02;  // 640x480 frames, as in model_builder_test
    ReferenceModelBuilder b(p);
    const auto poses = testdata::living_room_poses();
    for (const int n : {4, 5}) {
      Scan s = testdata::living_room_frame(n);
      s.T_odom_robot = poses[static_cast<std::size_t>(n - 1)];
      s.sensor_origin = Eigen::Vector3d(0.0, 0.0, 0.01 * n);
      if (n == 4) s.T_world_robot_true = poses[3];  // truth on one scan only
      // Colour the points, so that the colour path of the format is exercised too.
      s.points.colours.assign(s.points.size(), Rgb{200, 100, 50});
      s.points.colour_valid.assign(s.points.size(), 1);
      s.points.colour_valid[0] = 0;
      b.add(s);
    }
    return b.finish();
  }();
  return m;
}

ModelFormatError::Kind error_of(const std::vector<std::uint8_t>& bytes) {
  try {
    deserialise_model(bytes);
  } catch (const ModelFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("reference model"), std::string::npos) << e.what();
    return e.kind();
  }
  ADD_FAILURE() << "corrupted bytes were accepted";
  return ModelFormatError::Kind::kInvalid;
}

/// `bytes` with the header's CRC recomputed, so that a payload edit passes the checksum.
std::vector<std::uint8_t> with_crc(std::vector<std::uint8_t> bytes) {
  ByteWriter w;
  w.u32(crc32(std::span(bytes).subspan(20)));
  std::copy(w.bytes.begin(), w.bytes.end(), bytes.begin() + 16);
  return bytes;
}

TEST(ModelSerialisation, RoundTripIsExact) {
  const ReferenceModel& m = model();
  const std::vector<std::uint8_t> bytes = serialise_model(m);
  const ReferenceModel back = deserialise_model(bytes);
  EXPECT_EQ(serialise_model(back), bytes);  // byte-identical, hence every field equal
  ASSERT_EQ(back.size(), 2U);
  for (std::size_t k = 0; k < 2; ++k) {
    const ReferenceScan& a = m.scans()[k];
    const ReferenceScan& b = back.scans()[k];
    EXPECT_EQ(b.features.size(), a.features.size());
    EXPECT_EQ(cv::norm(a.features.descriptors, b.features.descriptors, cv::NORM_INF), 0.0);
    EXPECT_EQ(b.points.positions, a.points.positions);
    EXPECT_EQ(b.points.colours, a.points.colours);
    EXPECT_EQ(b.points.colour_valid, a.points.colour_valid);
    EXPECT_TRUE(back.info(k).T_model_robot.isApprox(m.info(k).T_model_robot, 0.0));
    EXPECT_EQ(back.info(k).sensor_origin, m.info(k).sensor_origin);
    EXPECT_EQ(back.info(k).placement, m.info(k).placement);
    EXPECT_EQ(back.info(k).registration.inliers, m.info(k).registration.inliers);
  }
  EXPECT_TRUE(back.info(0).T_world_robot_true);
  EXPECT_FALSE(back.info(1).T_world_robot_true);
  EXPECT_EQ(back.ndt().gaussians().size(), m.ndt().gaussians().size());
  EXPECT_TRUE(back.ndt().has_colour());
  EXPECT_DOUBLE_EQ(back.settings().features.contrast_threshold, 0.02);
  // SIFT descriptors are stored a byte per entry: the bytes are mostly descriptors.
  std::size_t keypoints = 0, points = 0;
  for (const auto& s : m.scans()) {
    keypoints += s.features.size();
    points += s.points.size();
  }
  const std::size_t rest = bytes.size() - points * 16 - m.ndt().serialise().size();
  EXPECT_LT(rest, keypoints * (128 + 23 + 8));  // 23: pixel, image, flag, position
  EXPECT_GT(rest, keypoints * (128 + 23));
  std::printf("%zu bytes for %zu keypoints, %zu + %zu kept points, %zu Gaussians\n", bytes.size(),
              keypoints, m.scans()[0].points.size(), m.scans()[1].points.size(),
              m.ndt().gaussians().size());
}

TEST(ModelSerialisation, PartsAloneRoundTripAsInTheWholeModel) {
  const ReferenceModel& m = model();
  std::vector<ModelScanInfo> info;
  std::vector<ReferenceScan> scans;
  for (std::size_t k = 0; k < m.size(); ++k) {
    const std::vector<std::uint8_t> bytes = serialise_model_scan(m.info(k), m.scans()[k]);
    ModelScan back = deserialise_model_scan(bytes);
    EXPECT_EQ(serialise_model_scan(back.info, back.scan), bytes);
    EXPECT_THROW(deserialise_model_scan(std::span(bytes).first(bytes.size() - 1)),
                 ModelFormatError);
    info.push_back(std::move(back.info));
    scans.push_back(std::move(back.scan));
  }
  const std::vector<std::uint8_t> settings = serialise_settings(m.settings());
  const ReferenceModel rebuilt(deserialise_settings(settings), std::move(info), std::move(scans),
                               m.ndt());
  // The parts put together are the same model, byte for byte.
  EXPECT_EQ(serialise_model(rebuilt), serialise_model(m));
  std::vector<std::uint8_t> longer = settings;
  longer.push_back(0);
  EXPECT_THROW(deserialise_settings(longer), ModelFormatError);
}

TEST(ModelSerialisation, CorruptionIsNamed) {
  const std::vector<std::uint8_t> good = serialise_model(model());
  using Kind = ModelFormatError::Kind;
  EXPECT_EQ(error_of({good.begin(), good.begin() + 10}), Kind::kTruncated);
  EXPECT_EQ(error_of({good.begin(), good.end() - 1}), Kind::kTruncated);
  std::vector<std::uint8_t> b = good;
  b[0] = 'X';
  EXPECT_EQ(error_of(b), Kind::kBadMagic);
  b = good;
  b[4] = 2;  // version 2
  EXPECT_EQ(error_of(b), Kind::kUnsupportedVersion);
  b = good;
  b[good.size() / 2] ^= 0x40;
  EXPECT_EQ(error_of(b), Kind::kChecksumMismatch);
  b = good;
  b.push_back(0);
  EXPECT_EQ(error_of(b), Kind::kInvalid);  // trailing byte
  // A payload whose scan count lies, with a valid checksum: the reader must not run off.
  // The count follows the settings (docs/model-format.md): 4 + 4 + 8 * 3 + 4 + 1 + 8 * 2 +
  // 4 + 8 * 2 + 1 + 8 * 2 + 4 * 3 + 8 + 4 + 4 + (8 + 1 + 4 * 3 + 4) = 143 bytes in.
  constexpr std::size_t kSettings = 143;
  b = good;
  b[20 + kSettings] = 0xFF;
  b[20 + kSettings + 1] = 0xFF;
  EXPECT_EQ(error_of(with_crc(b)), Kind::kInvalid);
  // The first scan's placement byte set to an unknown value.
  b = good;
  const std::size_t id_len = model().info(0).id.size();
  const std::size_t placement = 20 + kSettings + 8 + 4 + id_len + 96 + 24 + 96 + 1 + 96;
  ASSERT_LE(b[placement], 2);
  b[placement] = 7;
  EXPECT_EQ(error_of(with_crc(b)), Kind::kInvalid);
}

}  // namespace
}  // namespace patrol
