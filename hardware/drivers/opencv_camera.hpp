#pragma once

// A colour camera through OpenCV VideoCapture behind the Camera interface, with the
// backend named in the configuration: a V4L2 device (index or path), a GStreamer
// pipeline, an RTSP URL or video file (FFmpeg), or an image sequence (img_%04d.png).
// Capture runs on a worker thread so that a grab has a timeout even when the backend
// blocks; each grab flushes frames a live source had buffered, discards the frames the
// exposure needs to settle after a pan-tilt move, checks the size against the
// calibration, and reopens a source that stopped delivering (with backoff).

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

#include "hardware/devices/camera.hpp"
#include "hardware/devices/clock.hpp"
#include "hardware/devices/device_error.hpp"
#include "hardware/drivers/backoff.hpp"

namespace patrol::drivers {

enum class CameraBackend : std::uint8_t {
  kV4l2,       ///< `source` is a device index ("0") or path ("/dev/video0")
  kGStreamer,  ///< `source` is a pipeline ending in appsink
  kFfmpeg,     ///< `source` is a URL (rtsp://...) or a video file
  kImages,     ///< `source` is a printf pattern, e.g. /data/img_%04d.png
};

struct CameraConfig {
  CameraBackend backend = CameraBackend::kV4l2;
  std::string source = "0";
  /// The size every frame must have: the calibration's (paper Sec. VI-A: 1280 x 960).
  /// V4L2 devices are asked for it; a frame of another size is an error, never resized.
  int width = 1280;
  int height = 960;
  /// Frames discarded before the one returned, so auto exposure and the image have
  /// settled after a pan-tilt move. Applies to image sequences too (each grab then
  /// consumes settle_frames + 1 images).
  int settle_frames = 2;
  /// The source's frame period, s. A live grab that returns in less than half of it took
  /// a frame the backend had buffered (stale) rather than one exposed after the call.
  double frame_period_s = 1.0 / 15.0;
  int max_stale_frames = 16;  ///< a live grab flushes at most this many buffered frames
  double reconnect_initial_s = 0.5;
  double reconnect_max_s = 10.0;
};

/// A configuration from a source string: "v4l2:0", "v4l2:/dev/video0",
/// "gstreamer:<pipeline>", "rtsp://..." (FFmpeg), "ffmpeg:<url or file>",
/// "images:<pattern>". Other fields come from `base`. Throws std::invalid_argument
/// naming the string when the scheme is unknown.
CameraConfig parse_camera_source(std::string_view text, CameraConfig base = {});

/// What the camera reads frames from (VideoCapture, or a stand-in in tests). Called on
/// the camera's worker thread only.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual bool open() = 0;
  /// Takes the next frame off the source (blocks until one exists); false when none
  /// comes (device gone, end of sequence).
  virtual bool grab() = 0;
  /// Decodes the frame taken by the last grab().
  virtual bool retrieve(cv::Mat& frame) = 0;
  virtual void release() = 0;
  /// True for sources that deliver frames in real time and buffer them (cameras,
  /// streams); false for files read as fast as asked.
  virtual bool live() const = 0;
};

/// cv::VideoCapture with the backend of `config`.
std::unique_ptr<FrameSource> make_video_capture_source(const CameraConfig& config);

struct CameraMetrics {
  std::uint64_t frames = 0;         ///< frames returned
  std::uint64_t stale_flushed = 0;  ///< buffered frames dropped (older than the grab)
  std::uint64_t settle_discarded = 0;
  std::uint64_t timeouts = 0;
  std::uint64_t size_mismatches = 0;
  std::uint64_t disconnects = 0;  ///< times the source stopped delivering
  std::uint64_t reconnects = 0;
  std::uint64_t reconnect_failures = 0;
};

class OpencvCamera final : public Camera {
 public:
  /// `source` defaults to make_video_capture_source(config). Nothing is opened before
  /// open() or the first grab().
  OpencvCamera(CameraConfig config, Clock& clock, std::unique_ptr<FrameSource> source = nullptr);
  ~OpencvCamera() override;
  OpencvCamera(const OpencvCamera&) = delete;
  OpencvCamera& operator=(const OpencvCamera&) = delete;

  /// Opens the source now. Throws DeviceError (kDisconnected, kTimeout).
  void open(double timeout_s);

  int width() const override { return config_.width; }
  int height() const override { return config_.height; }
  /// The (settle_frames + 1)-th frame exposed after the call, stamped when it was taken
  /// off the source. Throws DeviceError: kTimeout, kDisconnected (the call that notices
  /// the loss; later calls reopen with backoff), kFault (wrong size or pixel type).
  CameraFrame grab(double timeout_s) override;

  CameraMetrics metrics() const;

 private:
  enum class Job { kOpen, kGrab };
  struct Result {
    std::optional<CameraFrame> frame;
    std::optional<DeviceErrorKind> error;
    std::string message;
  };

  Result run(Job job, double timeout_s);
  void work();
  Result capture(Job job);  ///< on the worker thread
  bool ensure_open(Result& failure);
  void lost(const std::string& why, Result& failure);

  CameraConfig config_;
  Clock& clock_;
  std::unique_ptr<FrameSource> source_;

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  bool busy_ = false;
  std::uint64_t requested_ = 0;  ///< id of the last job asked for
  std::uint64_t done_ = 0;       ///< id of the last job finished
  Job job_ = Job::kGrab;
  Result result_;
  CameraMetrics metrics_;

  // Worker thread only.
  bool open_ = false;
  bool ever_open_ = false;
  Backoff backoff_;

  std::thread worker_;
};

}  // namespace patrol::drivers
