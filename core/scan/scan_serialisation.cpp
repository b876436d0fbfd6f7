#include "core/scan/scan_serialisation.hpp"

#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "core/serialisation/byte_io.hpp"
#include "core/serialisation/framed_bytes.hpp"
#include "core/serialisation/geometry_bytes.hpp"

namespace patrol {
namespace {

constexpr Magic kMagic = {'P', 'S', 'C', 'N'};
constexpr int kMaxImageSide = 1 << 15;

[[noreturn]] void invalid(const std::string& what) { throw ScanFormatError("scan: " + what); }

void write_camera(ByteWriter& w, const PinholeCamera& c) {
  w.f64(c.fx);
  w.f64(c.fy);
  w.f64(c.cx);
  w.f64(c.cy);
  w.i32(c.width);
  w.i32(c.height);
}

PinholeCamera read_camera(ByteReader& rd, const std::string& who) {
  PinholeCamera c;
  c.fx = rd.f64();
  c.fy = rd.f64();
  c.cx = rd.f64();
  c.cy = rd.f64();
  c.width = rd.i32();
  c.height = rd.i32();
  if (!(c.fx > 0.0 && c.fy > 0.0) || !std::isfinite(c.cx) || !std::isfinite(c.cy) || c.width < 1 ||
      c.height < 1 || c.width > kMaxImageSide || c.height > kMaxImageSide) {
    invalid(who + ": camera intrinsics out of range");
  }
  return c;
}

void write_image(ByteWriter& w, const ScanImage& im) {
  write_camera(w, im.camera);
  write_transform(w, im.T_robot_camera);
  w.f64(im.stamp_s);
  std::vector<std::uint8_t> png;
  if (!im.bgr.empty()) {
    // Our own CV_8UC3 image: encoding it cannot fail short of memory.
    [[maybe_unused]] const bool ok = cv::imencode(".png", im.bgr, png);
  }
  w.u64(png.size());
  w.raw(png);
  const bool depth = !im.depth_m.empty();
  w.u8(depth ? 1 : 0);
  if (!depth) return;
  const cv::Mat d = im.depth_m.isContinuous() ? im.depth_m : im.depth_m.clone();
  w.i32(d.cols);
  w.i32(d.rows);
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) w.f32(d.at<float>(r, c));
  }
}

ScanImage read_image(ByteReader& rd, const std::string& who) {
  ScanImage im;
  im.camera = read_camera(rd, who);
  im.T_robot_camera = read_transform(rd, who + " camera pose");
  im.stamp_s = rd.f64();
  const std::uint64_t png_size = rd.u64();
  if (png_size > rd.remaining()) invalid(who + ": image size exceeds the payload");
  if (png_size > 0) {
    const std::span<const std::uint8_t> png = rd.raw(static_cast<std::size_t>(png_size));
    const cv::Mat buffer(1, static_cast<int>(png.size()), CV_8U,
                         const_cast<std::uint8_t*>(png.data()));
    im.bgr = cv::imdecode(buffer, cv::IMREAD_COLOR);
    if (im.bgr.empty()) invalid(who + ": colour image is not a readable PNG");
    if (im.bgr.cols != im.camera.width || im.bgr.rows != im.camera.height) {
      invalid(who + ": colour image size does not match the camera");
    }
  }
  if (rd.u8() != 0) {
    const int cols = rd.i32();
    const int rows = rd.i32();
    if (cols < 1 || rows < 1 || cols > kMaxImageSide || rows > kMaxImageSide ||
        static_cast<std::uint64_t>(cols) * static_cast<std::uint64_t>(rows) > rd.remaining() / 4) {
      invalid(who + ": depth image size out of range or exceeding the payload");
    }
    im.depth_m.create(rows, cols, CV_32F);
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) im.depth_m.at<float>(r, c) = rd.f32();
    }
  }
  return im;
}

}  // namespace

std::vector<std::uint8_t> serialise_scan(const Scan& scan) {
  ByteWriter w;
  w.str(scan.id);
  for (int a = 0; a < 3; ++a) w.f64(scan.sensor_origin[a]);
  write_transform(w, scan.T_odom_robot);
  w.u8(scan.T_world_robot_true ? 1 : 0);
  if (scan.T_world_robot_true) write_transform(w, *scan.T_world_robot_true);
  write_cloud(w, scan.points);
  write_fields(w, scan.points);
  w.u32(static_cast<std::uint32_t>(scan.images.size()));
  for (const ScanImage& im : scan.images) write_image(w, im);
  return frame(kMagic, kScanFormatVersion, w.bytes);
}

Scan deserialise_scan(std::span<const std::uint8_t> bytes) {
  std::span<const std::uint8_t> payload;
  try {
    payload = unframe(bytes, kMagic, kScanFormatVersion, "scan");
  } catch (const FrameError& e) {
    throw ScanFormatError(e.what());
  }
  try {
    ByteReader rd(payload);
    Scan scan;
    scan.id = rd.str();
    for (int a = 0; a < 3; ++a) scan.sensor_origin[a] = rd.f64();
    if (!scan.sensor_origin.allFinite()) invalid("sensor origin not finite");
    scan.T_odom_robot = read_transform(rd, "odometry");
    if (rd.u8() != 0) scan.T_world_robot_true = read_transform(rd, "true pose");
    scan.points = read_cloud(rd, "cloud");
    read_fields(rd, scan.points, "cloud");
    const std::uint32_t n = rd.u32();
    if (n > rd.remaining()) invalid("image count exceeds the payload");
    for (std::uint32_t k = 0; k < n; ++k) {
      scan.images.push_back(read_image(rd, "image " + std::to_string(k)));
    }
    if (rd.remaining() != 0) invalid("trailing bytes");
    return scan;
  } catch (const ByteUnderflow& e) {
    invalid(std::string("bytes end inside a record (a count lies): ") + e.what());
  } catch (const InvalidBytes& e) {
    invalid(e.what());
  }
}

}  // namespace patrol
