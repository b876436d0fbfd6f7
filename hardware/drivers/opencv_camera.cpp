#include "hardware/drivers/opencv_camera.hpp"

#include <chrono>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>

namespace patrol::drivers {

namespace {

constexpr const char* kDevice = "camera";

bool starts_with(std::string_view s, std::string_view prefix) {
  return s.substr(0, prefix.size()) == prefix;
}

class VideoCaptureSource final : public FrameSource {
 public:
  explicit VideoCaptureSource(CameraConfig config) : config_(std::move(config)) {}

  bool open() override {
    try {
      switch (config_.backend) {
        case CameraBackend::kV4l2: {
          const bool index = !config_.source.empty() &&
                             config_.source.find_first_not_of("0123456789") == std::string::npos;
          if (index) {
            capture_.open(std::stoi(config_.source), cv::CAP_V4L2);
          } else {
            capture_.open(config_.source, cv::CAP_V4L2);
          }
          if (capture_.isOpened()) {
            // Ask for the calibrated size and the shortest queue; drivers may ignore either.
            capture_.set(cv::CAP_PROP_FRAME_WIDTH, config_.width);
            capture_.set(cv::CAP_PROP_FRAME_HEIGHT, config_.height);
            capture_.set(cv::CAP_PROP_BUFFERSIZE, 1);
          }
          break;
        }
        case CameraBackend::kGStreamer:
          capture_.open(config_.source, cv::CAP_GSTREAMER);
          break;
        case CameraBackend::kFfmpeg:
          capture_.open(config_.source, cv::CAP_FFMPEG);
          break;
        case CameraBackend::kImages:
          capture_.open(config_.source, cv::CAP_IMAGES);
          break;
      }
    } catch (const cv::Exception&) {
      return false;
    }
    return capture_.isOpened();
  }
  bool grab() override {
    try {
      return capture_.grab();
    } catch (const cv::Exception&) {
      return false;
    }
  }
  bool retrieve(cv::Mat& frame) override {
    try {
      return capture_.retrieve(frame);
    } catch (const cv::Exception&) {
      return false;
    }
  }
  void release() override { capture_.release(); }
  bool live() const override { return config_.backend != CameraBackend::kImages; }

 private:
  CameraConfig config_;
  cv::VideoCapture capture_;
};

const char* backend_name(CameraBackend b) {
  switch (b) {
    case CameraBackend::kV4l2:
      return "V4L2";
    case CameraBackend::kGStreamer:
      return "GStreamer";
    case CameraBackend::kFfmpeg:
      return "FFmpeg";
    case CameraBackend::kImages:
      return "image sequence";
  }
  return "?";
}

}  // namespace

CameraConfig parse_camera_source(std::string_view text, CameraConfig base) {
  struct Scheme {
    std::string_view prefix;
    CameraBackend backend;
    bool keep_prefix;  ///< the prefix is part of the source (a URL scheme)
  };
  static constexpr Scheme kSchemes[] = {
      {"v4l2:", CameraBackend::kV4l2, false},     {"gstreamer:", CameraBackend::kGStreamer, false},
      {"ffmpeg:", CameraBackend::kFfmpeg, false}, {"images:", CameraBackend::kImages, false},
      {"rtsp://", CameraBackend::kFfmpeg, true},  {"rtsps://", CameraBackend::kFfmpeg, true},
      {"http://", CameraBackend::kFfmpeg, true},  {"https://", CameraBackend::kFfmpeg, true},
  };
  for (const Scheme& s : kSchemes) {
    if (!starts_with(text, s.prefix)) continue;
    base.backend = s.backend;
    base.source = std::string(s.keep_prefix ? text : text.substr(s.prefix.size()));
    if (base.source.empty()) {
      throw std::invalid_argument("camera source '" + std::string(text) + "': nothing after '" +
                                  std::string(s.prefix) + "'");
    }
    return base;
  }
  throw std::invalid_argument("camera source '" + std::string(text) +
                              "': expected v4l2:INDEX|PATH, gstreamer:PIPELINE, rtsp://URL, "
                              "ffmpeg:URL|FILE or images:PATTERN");
}

std::unique_ptr<FrameSource> make_video_capture_source(const CameraConfig& config) {
  return std::make_unique<VideoCaptureSource>(config);
}

OpencvCamera::OpencvCamera(CameraConfig config, Clock& clock, std::unique_ptr<FrameSource> source)
    : config_(std::move(config)),
      clock_(clock),
      source_(source ? std::move(source) : make_video_capture_source(config_)),
      backoff_(config_.reconnect_initial_s, config_.reconnect_max_s) {
  if (config_.width <= 0 || config_.height <= 0) {
    throw std::invalid_argument("camera: width and height (the calibration's) must be positive");
  }
  if (config_.settle_frames < 0 || config_.max_stale_frames < 0 ||
      !(config_.frame_period_s > 0.0)) {
    throw std::invalid_argument("camera: negative frame counts or a period that is not positive");
  }
  worker_ = std::thread([this] { work(); });
}

OpencvCamera::~OpencvCamera() {
  {
    const std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  // A backend blocked in a read returns on its own timeout (V4L2 select, FFmpeg's
  // interrupt callback); the worker is joined, never abandoned with `this`.
  worker_.join();
  if (open_) source_->release();
}

void OpencvCamera::open(double timeout_s) {
  const Result r = run(Job::kOpen, timeout_s);
  if (r.error) throw DeviceError(*r.error, kDevice, r.message);
}

CameraFrame OpencvCamera::grab(double timeout_s) {
  Result r = run(Job::kGrab, timeout_s);
  if (r.error) throw DeviceError(*r.error, kDevice, r.message);
  return std::move(*r.frame);
}

CameraMetrics OpencvCamera::metrics() const {
  const std::lock_guard lock(mutex_);
  return metrics_;
}

OpencvCamera::Result OpencvCamera::run(Job job, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_s));
  std::unique_lock lock(mutex_);
  char text[128];
  // A grab that timed out earlier may still be blocked in the backend.
  if (!cv_.wait_until(lock, deadline, [this] { return !busy_; })) {
    ++metrics_.timeouts;
    std::snprintf(text, sizeof text, "%s %s: still blocked in an earlier capture after %.2f s",
                  backend_name(config_.backend), config_.source.c_str(), timeout_s);
    return {std::nullopt, DeviceErrorKind::kTimeout, text};
  }
  const std::uint64_t id = ++requested_;
  job_ = job;
  busy_ = true;
  cv_.notify_all();
  if (!cv_.wait_until(lock, deadline, [this, id] { return done_ >= id; })) {
    ++metrics_.timeouts;
    std::snprintf(text, sizeof text, "%s %s: no frame within %.2f s", backend_name(config_.backend),
                  config_.source.c_str(), timeout_s);
    return {std::nullopt, DeviceErrorKind::kTimeout, text};
  }
  return std::move(result_);
}

void OpencvCamera::work() {
  std::unique_lock lock(mutex_);
  for (;;) {
    cv_.wait(lock, [this] { return stop_ || requested_ > done_; });
    if (stop_) return;
    const std::uint64_t id = requested_;
    const Job job = job_;
    lock.unlock();
    Result r = capture(job);
    lock.lock();
    result_ = std::move(r);
    done_ = id;
    busy_ = false;
    cv_.notify_all();
  }
}

void OpencvCamera::lost(const std::string& why, Result& failure) {
  source_->release();
  open_ = false;
  {
    const std::lock_guard lock(mutex_);
    ++metrics_.disconnects;
  }
  failure = {std::nullopt, DeviceErrorKind::kDisconnected,
             std::string(backend_name(config_.backend)) + " " + config_.source + ": " + why};
}

bool OpencvCamera::ensure_open(Result& failure) {
  if (open_) return true;
  const double now = clock_.now_s();
  if (!backoff_.ready(now)) {
    failure = {std::nullopt, DeviceErrorKind::kDisconnected,
               std::string(backend_name(config_.backend)) + " " + config_.source +
                   ": not available" + backoff_.wait_text(now)};
    return false;
  }
  if (!source_->open()) {
    source_->release();
    backoff_.failed(clock_.now_s());
    const std::lock_guard lock(mutex_);
    if (ever_open_) ++metrics_.reconnect_failures;
    failure = {std::nullopt, DeviceErrorKind::kDisconnected,
               std::string("cannot open ") + backend_name(config_.backend) + " " + config_.source};
    return false;
  }
  backoff_.reset();
  open_ = true;
  if (ever_open_) {
    const std::lock_guard lock(mutex_);
    ++metrics_.reconnects;
  }
  ever_open_ = true;
  return true;
}

OpencvCamera::Result OpencvCamera::capture(Job job) {
  Result failure;
  if (!ensure_open(failure)) return failure;
  if (job == Job::kOpen) return {};

  // Frames exposed after this call: a live source first hands out what it buffered, and
  // those come back at once; the first grab that has to wait is a new exposure.
  int fresh = 0;
  std::uint64_t stale = 0;
  if (source_->live()) {
    for (int i = 0; i <= config_.max_stale_frames; ++i) {
      const double t0 = clock_.now_s();
      if (!source_->grab()) {
        lost("no frame (device gone or stream ended)", failure);
        return failure;
      }
      if (clock_.now_s() - t0 >= 0.5 * config_.frame_period_s) {
        fresh = 1;
        break;
      }
      ++stale;
    }
    // With a buffer deeper than max_stale_frames the last one taken counts as fresh.
    if (fresh == 0) {
      fresh = 1;
      --stale;
    }
  }
  double stamp = clock_.now_s();
  while (fresh < config_.settle_frames + 1) {
    if (!source_->grab()) {
      lost(source_->live() ? "no frame (device gone or stream ended)" : "end of image sequence",
           failure);
      return failure;
    }
    stamp = clock_.now_s();
    ++fresh;
  }
  cv::Mat frame;
  if (!source_->retrieve(frame) || frame.empty()) {
    lost("a frame could not be decoded", failure);
    return failure;
  }
  {
    const std::lock_guard lock(mutex_);
    metrics_.stale_flushed += stale;
    metrics_.settle_discarded += static_cast<std::uint64_t>(config_.settle_frames);
  }
  if (frame.depth() != CV_8U) {
    return {std::nullopt, DeviceErrorKind::kFault,
            "frames are not 8-bit (depth " + std::to_string(frame.depth()) + ")"};
  }
  if (frame.channels() == 1) {
    cv::cvtColor(frame, frame, cv::COLOR_GRAY2BGR);
  } else if (frame.channels() == 4) {
    cv::cvtColor(frame, frame, cv::COLOR_BGRA2BGR);
  }
  if (frame.cols != config_.width || frame.rows != config_.height) {
    const std::lock_guard lock(mutex_);
    ++metrics_.size_mismatches;
    return {std::nullopt, DeviceErrorKind::kFault,
            "frame is " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) +
                ", the calibration expects " + std::to_string(config_.width) + "x" +
                std::to_string(config_.height)};
  }
  {
    const std::lock_guard lock(mutex_);
    ++metrics_.frames;
  }
  return {CameraFrame{frame, stamp}, std::nullopt, {}};
}

}  // namespace patrol::drivers
