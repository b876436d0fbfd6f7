// The OpenCV camera driver: the real VideoCapture on an image sequence written to a
// temporary directory (settling frames, size check, end of sequence and reopening), and
// a scripted live source for what files cannot show (buffered stale frames, a backend
// that blocks, a device that cannot be opened).

#include "hardware/drivers/opencv_camera.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <thread>

namespace patrol::drivers {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

struct TempDir {
  TempDir() {
    std::string templ = (fs::temp_directory_path() / "patrol-camera-XXXXXX").string();
    path = ::mkdtemp(templ.data());
  }
  ~TempDir() { fs::remove_all(path); }
  fs::path path;
};

/// Writes img_0000.png .. img_{n-1}.png, image k filled with grey level 10 k.
std::string write_sequence(const fs::path& dir, int n, int width, int height, int type = CV_8UC3) {
  for (int k = 0; k < n; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "img_%04d.png", k);
    const cv::Mat image(height, width, type, cv::Scalar::all(10 * k));
    cv::imwrite((dir / name).string(), image);
  }
  return (dir / "img_%04d.png").string();
}

int index_of(const CameraFrame& f) { return f.bgr.at<cv::Vec3b>(0, 0)[0] / 10; }

CameraConfig sequence_config(const std::string& pattern, int settle) {
  CameraConfig c = parse_camera_source("images:" + pattern);
  c.width = 64;
  c.height = 48;
  c.settle_frames = settle;
  c.reconnect_initial_s = 0.05;
  c.reconnect_max_s = 0.2;
  return c;
}

TEST(CameraSource, ParsesEveryBackend) {
  EXPECT_EQ(parse_camera_source("v4l2:0").backend, CameraBackend::kV4l2);
  EXPECT_EQ(parse_camera_source("v4l2:0").source, "0");
  EXPECT_EQ(parse_camera_source("v4l2:/dev/video2").source, "/dev/video2");
  const CameraConfig g = parse_camera_source("gstreamer:videotestsrc ! videoconvert ! appsink");
  EXPECT_EQ(g.backend, CameraBackend::kGStreamer);
  EXPECT_EQ(g.source, "videotestsrc ! videoconvert ! appsink");
  const CameraConfig r = parse_camera_source("rtsp://10.0.0.5:554/stream1");
  EXPECT_EQ(r.backend, CameraBackend::kFfmpeg);
  EXPECT_EQ(r.source, "rtsp://10.0.0.5:554/stream1");  // the scheme belongs to the URL
  EXPECT_EQ(parse_camera_source("ffmpeg:/data/run.mkv").source, "/data/run.mkv");
  EXPECT_EQ(parse_camera_source("images:/d/img_%04d.png").backend, CameraBackend::kImages);
  EXPECT_THROW(parse_camera_source("/dev/video0"), std::invalid_argument);
  EXPECT_THROW(parse_camera_source("v4l2:"), std::invalid_argument);
}

TEST(OpencvCamera, ImageSequenceSkipsTheSettlingFrames) {
  TempDir dir;
  const std::string pattern = write_sequence(dir.path, 12, 64, 48);
  SteadyClock clock;
  OpencvCamera camera(sequence_config(pattern, 2), clock);
  camera.open(5.0);
  // Each grab consumes 2 settling images and returns the third: 2, 5, 8, 11.
  for (const int expected : {2, 5, 8, 11}) {
    const double t0 = clock.now_s();
    const CameraFrame f = camera.grab(5.0);
    EXPECT_EQ(index_of(f), expected);
    EXPECT_EQ(f.bgr.type(), CV_8UC3);
    EXPECT_GE(f.stamp_s, t0);
    EXPECT_LE(f.stamp_s, clock.now_s());
  }
  const CameraMetrics m = camera.metrics();
  EXPECT_EQ(m.frames, 4U);
  EXPECT_EQ(m.settle_discarded, 8U);
  EXPECT_EQ(m.stale_flushed, 0U);  // files are not live: nothing is "buffered"
}

TEST(OpencvCamera, EndOfSequenceIsADisconnectionThenItIsReopened) {
  TempDir dir;
  const std::string pattern = write_sequence(dir.path, 3, 64, 48);
  SteadyClock clock;
  OpencvCamera camera(sequence_config(pattern, 0), clock);
  for (const int expected : {0, 1, 2}) EXPECT_EQ(index_of(camera.grab(5.0)), expected);
  try {
    camera.grab(5.0);
    FAIL() << "a frame past the end of the sequence";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
  }
  EXPECT_EQ(index_of(camera.grab(5.0)), 0);  // reopened: from the start
  const CameraMetrics m = camera.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
}

TEST(OpencvCamera, AFrameOfAnotherSizeThanTheCalibrationIsAFault) {
  TempDir dir;
  const std::string pattern = write_sequence(dir.path, 2, 80, 60);
  SteadyClock clock;
  OpencvCamera camera(sequence_config(pattern, 0), clock);  // expects 64 x 48
  try {
    camera.grab(5.0);
    FAIL() << "an 80x60 frame passed as 64x48";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kFault);
    EXPECT_NE(std::string(e.what()).find("80x60"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("64x48"), std::string::npos) << e.what();
  }
  EXPECT_EQ(camera.metrics().size_mismatches, 1U);
}

TEST(OpencvCamera, GreyImagesBecomeColour) {
  TempDir dir;
  const std::string pattern = write_sequence(dir.path, 2, 64, 48, CV_8UC1);
  SteadyClock clock;
  OpencvCamera camera(sequence_config(pattern, 0), clock);
  const CameraFrame f = camera.grab(5.0);
  EXPECT_EQ(f.bgr.type(), CV_8UC3);
}

TEST(OpencvCamera, AMissingSequenceCannotBeOpened) {
  TempDir dir;
  SteadyClock clock;
  OpencvCamera camera(sequence_config((dir.path / "img_%04d.png").string(), 0), clock);
  try {
    camera.open(5.0);
    FAIL() << "opened an empty directory";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
  }
}

/// A live source: `buffered` frames wait in its queue at the start (they come back at
/// once), every later frame takes one period. Frames are numbered in their grey level.
class ScriptedSource final : public FrameSource {
 public:
  ScriptedSource(int buffered, std::chrono::milliseconds period)
      : buffered_(buffered), period_(period) {}
  bool open() override { return opens_++ >= fail_opens_; }
  bool grab() override {
    if (block_for_.load().count() > 0) std::this_thread::sleep_for(block_for_.exchange(0ms));
    if (buffered_ > 0) {
      --buffered_;
    } else {
      std::this_thread::sleep_for(period_);
    }
    ++grabbed_;
    return true;
  }
  bool retrieve(cv::Mat& frame) override {
    frame = cv::Mat(4, 4, CV_8UC3, cv::Scalar::all(grabbed_));
    return true;
  }
  void release() override {}
  bool live() const override { return true; }

  int fail_opens_ = 0;
  std::atomic<std::chrono::milliseconds> block_for_{0ms};

 private:
  int buffered_;
  std::chrono::milliseconds period_;
  int opens_ = 0;
  int grabbed_ = 0;
};

CameraConfig scripted_config() {
  CameraConfig c;
  c.width = 4;
  c.height = 4;
  c.settle_frames = 1;
  c.frame_period_s = 0.02;
  c.reconnect_initial_s = 0.1;
  c.reconnect_max_s = 0.1;
  return c;
}

TEST(OpencvCamera, LiveSourceFlushesBufferedFramesThenSettles) {
  auto source = std::make_unique<ScriptedSource>(5, 20ms);
  SteadyClock clock;
  OpencvCamera camera(scripted_config(), clock, std::move(source));
  const CameraFrame f = camera.grab(2.0);
  // 5 buffered frames flushed, frame 6 is the first exposed after the call, frame 7
  // after the one settling frame is returned.
  EXPECT_EQ(f.bgr.at<cv::Vec3b>(0, 0)[0], 7);
  const CameraMetrics m = camera.metrics();
  EXPECT_EQ(m.stale_flushed, 5U);
  EXPECT_EQ(m.settle_discarded, 1U);
}

TEST(OpencvCamera, ABlockedBackendTimesOutAndRecovers) {
  auto source = std::make_unique<ScriptedSource>(0, 20ms);
  ScriptedSource& script = *source;
  SteadyClock clock;
  OpencvCamera camera(scripted_config(), clock, std::move(source));
  camera.grab(2.0);
  script.block_for_ = 600ms;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    camera.grab(0.2);
    FAIL() << "a frame from a blocked backend";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 400ms);  // the caller was not held up
  EXPECT_THROW(camera.grab(0.1), DeviceError);              // still blocked: times out at once
  const CameraFrame f = camera.grab(2.0);                   // the backend came back
  EXPECT_FALSE(f.bgr.empty());
  EXPECT_EQ(camera.metrics().timeouts, 2U);
}

TEST(OpencvCamera, ADeviceThatCannotBeOpenedIsRetriedWithBackoff) {
  auto source = std::make_unique<ScriptedSource>(0, 20ms);
  source->fail_opens_ = 2;
  SteadyClock clock;
  OpencvCamera camera(scripted_config(), clock, std::move(source));
  EXPECT_THROW(camera.grab(1.0), DeviceError);  // first open fails
  try {
    camera.grab(1.0);  // within the backoff: not even tried
    FAIL();
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("next reopening"), std::string::npos) << e.what();
  }
  std::this_thread::sleep_for(150ms);
  EXPECT_THROW(camera.grab(1.0), DeviceError);  // second open fails
  std::this_thread::sleep_for(150ms);
  EXPECT_FALSE(camera.grab(1.0).bgr.empty());  // third succeeds
}

}  // namespace
}  // namespace patrol::drivers
