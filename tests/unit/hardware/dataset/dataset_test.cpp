#include "hardware/dataset/dataset.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "core/scan/colourise.hpp"
#include "hardware/dataset/sweep_file.hpp"

namespace patrol {
namespace {
namespace fs = std::filesystem;

/// A fresh directory per test, removed afterwards.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / (std::string("patrol_dataset_") + info->test_suite_name() +
                                         "_" + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  in.seekg(0, std::ios::end);
  std::string text(static_cast<std::size_t>(in.tellg()), '\0');
  in.seekg(0);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  return text;
}

Calibration small_calibration() {
  Calibration c;
  c.camera = PinholeCamera{40.0, 41.0, 31.5, 23.5, 64, 48};
  c.T_robot_pantilt = planar_pose(0.1, -0.2, 0.3) * Transform(Eigen::Translation3d(0, 0, 0.9));
  return c;
}

RawScan synthetic_scan(std::uint32_t seed, bool with_ids) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> range(0, 8000);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  RawScan raw;
  raw.id = "scan_" + std::to_string(seed);
  raw.stamp_s = 12.5 + seed;
  raw.T_odom_robot = planar_pose(u(rng), u(rng), u(rng));
  raw.T_world_robot_true = planar_pose(u(rng), u(rng), u(rng));
  for (int s = 0; s < 2; ++s) {
    RawSweep sweep;
    sweep.pan_deg = -60.0 + 60.0 * s;
    sweep.tilt_from_deg = -40.0;
    sweep.tilt_to_deg = 30.0;
    for (int k = 0; k < 5; ++k) sweep.pantilt.push_back({0.1 * k, sweep.pan_deg, -40.0 + 14.0 * k});
    for (int l = 0; l < 4; ++l) {
      LaserLine line;
      line.stamp_s = 0.05 + 0.1 * l;
      line.first_angle_deg = -50.0;
      line.step_deg = 0.25;
      for (int b = 0; b < 401; ++b) {
        const int r = range(rng);
        const bool ret = r > 300;
        line.range_mm.push_back(ret ? static_cast<std::uint16_t>(r) : 0);
        line.no_return.push_back(ret ? NoReturn::kNone : NoReturn::kLowSignal);
        if (with_ids) line.object_id.push_back(ret ? b % 7 : -1);
      }
      sweep.lines.push_back(std::move(line));
    }
    raw.sweeps.push_back(std::move(sweep));
  }
  for (int i = 0; i < 3; ++i) {
    RawImage im;
    im.bgr = cv::Mat(48, 64, CV_8UC3);
    cv::randu(im.bgr, 0, 256);
    im.stamp_s = 3.0 + i;
    im.pantilt = {3.0 + i, -30.0 + 30.0 * i, -5.0};
    raw.images.push_back(im);
  }
  return raw;
}

void expect_same_transform(const Transform& a, const Transform& b) {
  // Stored as a quaternion with 17 significant digits: exact to rounding.
  EXPECT_TRUE(a.isApprox(b, 1e-12)) << a.matrix() << "\nvs\n" << b.matrix();
}

TEST(Dataset, WriteReadRoundTripKeepsEverything) {
  TempDir dir;
  DatasetInfo info;
  info.source = "unit test";
  info.calibration = small_calibration();
  info.object_names = {{0, "wall"}, {3, "chair B"}};
  const RawScan a = synthetic_scan(1, true);
  const RawScan b = synthetic_scan(2, false);
  {
    DatasetWriter w(dir.path(), info);
    w.add(a);
    w.add(b);
  }
  const DatasetReader r(dir.path());
  ASSERT_EQ(r.size(), 2U);
  EXPECT_EQ(r.info().source, "unit test");
  EXPECT_EQ(r.info().object_names, info.object_names);
  expect_same_transform(r.info().calibration.T_robot_pantilt, info.calibration.T_robot_pantilt);
  expect_same_transform(r.info().calibration.T_pantilt_camera, info.calibration.T_pantilt_camera);
  EXPECT_EQ(r.info().calibration.camera.fy, 41.0);

  for (std::size_t k = 0; k < 2; ++k) {
    const RawScan& in = k == 0 ? a : b;
    const RawScan out = r.read(k);
    EXPECT_EQ(out.id, in.id);
    EXPECT_EQ(out.stamp_s, in.stamp_s);
    expect_same_transform(out.T_odom_robot, in.T_odom_robot);
    ASSERT_TRUE(out.T_world_robot_true.has_value());
    expect_same_transform(*out.T_world_robot_true, *in.T_world_robot_true);
    ASSERT_EQ(out.sweeps.size(), in.sweeps.size());
    for (std::size_t s = 0; s < in.sweeps.size(); ++s) {
      EXPECT_EQ(out.sweeps[s].pan_deg, in.sweeps[s].pan_deg);
      ASSERT_EQ(out.sweeps[s].pantilt.size(), in.sweeps[s].pantilt.size());
      EXPECT_EQ(out.sweeps[s].pantilt[3].tilt_deg, in.sweeps[s].pantilt[3].tilt_deg);
      ASSERT_EQ(out.sweeps[s].lines.size(), in.sweeps[s].lines.size());
      for (std::size_t l = 0; l < in.sweeps[s].lines.size(); ++l) {
        const LaserLine& x = in.sweeps[s].lines[l];
        const LaserLine& y = out.sweeps[s].lines[l];
        EXPECT_EQ(y.stamp_s, x.stamp_s);
        EXPECT_EQ(y.range_mm, x.range_mm);
        EXPECT_EQ(y.no_return, x.no_return);
        EXPECT_EQ(y.object_id, x.object_id);
      }
    }
    ASSERT_EQ(out.images.size(), in.images.size());
    for (std::size_t i = 0; i < in.images.size(); ++i) {
      EXPECT_EQ(cv::norm(out.images[i].bgr, in.images[i].bgr, cv::NORM_INF), 0.0);
      EXPECT_EQ(out.images[i].pantilt.pan_deg, in.images[i].pantilt.pan_deg);
    }
  }
}

/// One synthetic RGB-D frame: random colour, depths 0.3..5 m in millimetres with holes.
RawScan synthetic_rgbd(std::uint32_t seed) {
  RawScan raw;
  raw.id = "rgbd_" + std::to_string(seed);
  raw.stamp_s = 100.0 + seed;
  raw.T_odom_robot = planar_pose(0.3, -0.1, 0.7);
  RgbdFrame f;
  f.camera = PinholeCamera{52.0, 53.0, 31.5, 23.5, 64, 48};
  f.bgr = cv::Mat(48, 64, CV_8UC3);
  cv::randu(f.bgr, 0, 256);
  f.depth = cv::Mat(48, 64, CV_16UC1);
  cv::randu(f.depth, 300, 5000);
  f.depth(cv::Rect(10, 10, 5, 5)).setTo(0);  // no reading there
  f.depth_units_per_m = 5000.0;              // TUM RGB-D's scale
  f.T_robot_camera =
      Transform(Eigen::Translation3d(0.05, 0.0, 1.2)) * Calibration::default_T_pantilt_camera(0.0);
  f.stamp_s = raw.stamp_s + 0.01;
  raw.rgbd = std::move(f);
  return raw;
}

TEST(Dataset, RgbdRoundTripKeepsTheDepthBitExact) {
  TempDir dir;
  const RawScan in = synthetic_rgbd(4);
  DatasetInfo info;
  info.calibration = small_calibration();  // the laser scan's images are 64 x 48
  {
    DatasetWriter w(dir.path(), info);
    w.add(in);
    w.add(synthetic_scan(5, false));  // both kinds in one dataset
  }
  const DatasetReader r(dir.path());
  ASSERT_EQ(r.size(), 2U);
  const RawScan out = r.read(0);
  EXPECT_EQ(out.id, in.id);
  EXPECT_TRUE(out.sweeps.empty());
  ASSERT_TRUE(out.rgbd.has_value());
  const RgbdFrame& a = *in.rgbd;
  const RgbdFrame& b = *out.rgbd;
  ASSERT_EQ(b.depth.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.bgr, b.bgr, cv::NORM_INF), 0.0);
  EXPECT_EQ(b.depth_units_per_m, 5000.0);
  EXPECT_EQ(b.camera.fx, 52.0);
  EXPECT_EQ(b.camera.fy, 53.0);
  EXPECT_EQ(b.camera.cx, 31.5);
  EXPECT_EQ(b.camera.width, 64);
  EXPECT_EQ(b.stamp_s, a.stamp_s);
  expect_same_transform(b.T_robot_camera, a.T_robot_camera);
  expect_same_transform(out.T_odom_robot, in.T_odom_robot);
  EXPECT_FALSE(out.T_world_robot_true.has_value());
  EXPECT_EQ(r.read(1).sweeps.size(), 2U);
}

TEST(Dataset, WriterRefusesAScanTheReaderWouldReject) {
  TempDir dir;
  DatasetWriter w(dir.path(), DatasetInfo{});  // 1280 x 960 camera
  try {
    w.add(synthetic_scan(5, false));  // 64 x 48 images
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scan_5: images[0]: must be 8-bit colour of the "
                                         "calibration's size 1280x960"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(w.size(), 0U);
  EXPECT_EQ(DatasetReader(dir.path()).size(), 0U);  // still a valid, empty dataset
}

TEST(Dataset, RgbdDepthOfWrongDepthIsNamed) {
  TempDir dir;
  {
    DatasetWriter w(dir.path(), DatasetInfo{});
    w.add(synthetic_rgbd(4));
  }
  // An 8-bit depth image (a common conversion mistake) loses the range: refused.
  const fs::path depth = dir.path() / "scans" / "rgbd_4" / "depth.png";
  cv::imwrite(depth.string(), cv::Mat(48, 64, CV_8UC1, cv::Scalar(9)));
  try {
    DatasetReader(dir.path()).read(0);
    FAIL() << "no DatasetError";
  } catch (const DatasetError& e) {
    EXPECT_EQ(e.file(), depth);
    EXPECT_EQ(e.field(), "(pixels)");
    EXPECT_NE(std::string(e.what()).find("must be 16-bit depth image"), std::string::npos)
        << e.what();
  }
}

class CorruptDataset : public ::testing::Test {
 protected:
  void SetUp() override {
    DatasetInfo info;
    info.calibration = small_calibration();
    DatasetWriter w(dir.path(), info);
    w.add(synthetic_scan(7, true));
    scan_dir = dir.path() / "scans" / "scan_7";
  }
  /// The message of the DatasetError reading scan 0 throws (fails the test if none).
  std::string read_error() {
    try {
      DatasetReader(dir.path()).read(0);
    } catch (const DatasetError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no DatasetError";
    return {};
  }
  void edit_scan_json(const std::string& from, const std::string& to) {
    const fs::path p = scan_dir / "scan.json";
    std::string text = slurp(p);
    const auto pos = text.find(from);
    ASSERT_NE(pos, std::string::npos) << from;
    text.replace(pos, from.size(), to);
    std::ofstream(p, std::ios::trunc) << text;
  }
  TempDir dir;
  fs::path scan_dir;
};

TEST_F(CorruptDataset, FlippedSweepByteNamesFileAndChecksum) {
  const fs::path bin = scan_dir / "sweep_1.bin";
  std::fstream f(bin, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(500);
  f.put('\x5a');
  f.close();
  const std::string e = read_error();
  EXPECT_NE(e.find("sweep_1.bin"), std::string::npos) << e;
  EXPECT_NE(e.find("crc32: checksum mismatch"), std::string::npos) << e;
}

TEST_F(CorruptDataset, TruncatedSweepSaysTruncated) {
  const fs::path bin = scan_dir / "sweep_0.bin";
  fs::resize_file(bin, fs::file_size(bin) - 10);
  const std::string e = read_error();
  EXPECT_NE(e.find("sweep_0.bin: payload_bytes"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
}

TEST_F(CorruptDataset, MissingFieldIsNamedWithItsPath) {
  edit_scan_json("\"tilt_deg\"", "\"tilt_degrees\"");
  const std::string e = read_error();
  EXPECT_NE(e.find("scan.json: images[0].pantilt.tilt_deg: missing"), std::string::npos) << e;
}

TEST_F(CorruptDataset, WrongTypeIsNamed) {
  edit_scan_json("\"kind\": \"laser\"", "\"kind\": 7");
  const std::string e = read_error();
  EXPECT_NE(e.find("scan.json: kind: must be a string"), std::string::npos) << e;
}

TEST_F(CorruptDataset, ImageOfWrongSizeIsNamed) {
  cv::imwrite((scan_dir / "image_2.png").string(), cv::Mat(10, 10, CV_8UC3, cv::Scalar(1, 2, 3)));
  const std::string e = read_error();
  EXPECT_NE(e.find("image_2.png: (size): 10x10 pixels, expected 64x48"), std::string::npos) << e;
}

TEST_F(CorruptDataset, PathInFileNameIsRefused) {
  edit_scan_json("\"sweep_0.bin\"", "\"../../etc/passwd\"");
  const std::string e = read_error();
  EXPECT_NE(e.find("sweeps[0].file: must be a plain file name"), std::string::npos) << e;
}

TEST_F(CorruptDataset, UnknownNoReturnCodeIsNamedEvenWithValidChecksum) {
  // A writer bug (not damage): the checksum is right, the content is not.
  const fs::path bin = scan_dir / "sweep_0.bin";
  const std::string text = slurp(bin);
  const std::vector<std::uint8_t> bytes(text.begin(), text.end());
  RawSweep s;
  decode_sweep(bytes, bin, s);
  s.lines[2].no_return[5] = static_cast<NoReturn>(42);
  s.lines[2].range_mm[5] = 0;
  const auto bad = encode_sweep(s);
  std::ofstream(bin, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(bad.data()), static_cast<std::streamsize>(bad.size()));
  const std::string e = read_error();
  EXPECT_NE(e.find("sweep_0.bin: lines[2].no_return[5]: unknown reason code 42"), std::string::npos)
      << e;
}

TEST_F(CorruptDataset, TruncatedScanJsonNamesFile) {
  const fs::path p = scan_dir / "scan.json";
  fs::resize_file(p, fs::file_size(p) / 2);
  const std::string e = read_error();
  EXPECT_NE(e.find("scan.json: (file): not valid JSON"), std::string::npos) << e;
}

TEST_F(CorruptDataset, MissingSweepFileIsNamed) {
  fs::remove(scan_dir / "sweep_1.bin");
  const std::string e = read_error();
  EXPECT_NE(e.find("sweep_1.bin: (file): missing"), std::string::npos) << e;
}

TEST_F(CorruptDataset, BadVersionInIndexIsNamed) {
  const fs::path p = dir.path() / "dataset.json";
  std::string text = slurp(p);
  const auto pos = text.find("\"version\": 1");
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, 12, "\"version\": 9");
  std::ofstream(p, std::ios::trunc) << text;
  try {
    DatasetReader r(dir.path());
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("dataset.json: version: unsupported version 9"),
              std::string::npos)
        << e.what();
  }
}

// The real RGB-D frames of ../shared/testdata/real-rgbd/living-room run through the same
// dataset and colourise() as the laser scans.
TEST(RgbdImport, LivingRoomImportsAndColourises) {
  const fs::path in = fs::path(PATROL_TESTDATA_DIR) / "real-rgbd" / "living-room";
  if (!fs::exists(in)) GTEST_SKIP() << "no test data at " << in;
  TempDir dir;
  RgbdImportOptions opt;
  opt.camera = PinholeCamera{518.0, 519.0, 325.5, 253.5, 640, 480};  // README
  opt.depth_units_per_m = 1000.0;                                    // README: millimetres
  ASSERT_EQ(import_rgbd_folder(in, dir.path(), opt), 5U);
  const DatasetReader r(dir.path());
  ASSERT_EQ(r.size(), 5U);
  const RawScan raw = r.read(2);
  ASSERT_TRUE(raw.rgbd.has_value());

  const cv::Mat depth = cv::imread((in / "depth" / "3.pgm").string(), cv::IMREAD_ANYDEPTH);
  ASSERT_EQ(cv::norm(depth, raw.rgbd->depth, cv::NORM_INF), 0.0);  // bit-exact copy

  ColouriseParams p;
  p.rgbd_stride_px = 1;
  const Scan scan = colourise(raw, r.info().calibration, p);
  EXPECT_EQ(scan.points.size(), static_cast<std::size_t>(cv::countNonZero(depth)) -
                                    static_cast<std::size_t>(cv::countNonZero(depth > 8000)));
  // Pixel (cx, cy) at depth d lies d metres straight ahead of the robot (x forward).
  const std::uint16_t d = depth.at<std::uint16_t>(253, 325);
  ASSERT_GT(d, 0);
  const Eigen::Vector3d ahead =
      raw.rgbd->T_robot_camera * opt.camera.unproject(325, 253, d / 1000.0);
  EXPECT_NEAR(ahead.x(), d / 1000.0, 1e-12);
  EXPECT_NEAR(ahead.y(), (325.5 - 325) / 518.0 * d / 1000.0, 1e-12);
  // Pose line 3 is camera-to-world; odometry is robot-to-odom = pose * T_camera_robot.
  const Transform T_world_camera = raw.T_odom_robot * raw.rgbd->T_robot_camera;
  EXPECT_NEAR(T_world_camera.translation().x(), -0.970912, 1e-6) << T_world_camera.matrix();
}

}  // namespace
}  // namespace patrol
