// The byte form of a ReferenceModel (docs/model-format.md).

#include "core/model/model_serialisation.hpp"

#include <cassert>
#include <cmath>
#include <cstring>

#include "core/serialisation/byte_io.hpp"
#include "core/serialisation/framed_bytes.hpp"
#include "core/serialisation/geometry_bytes.hpp"

namespace patrol {
namespace {

constexpr Magic kMagic = {'P', 'M', 'D', 'L'};
constexpr int kDescriptorLength = 128;  // SIFT
enum class DescriptorEncoding : std::uint8_t { kU8 = 0, kF32 = 1 };

[[noreturn]] void invalid(const std::string& what) {
  throw ModelFormatError(ModelFormatError::Kind::kInvalid, "reference model: " + what);
}

void write_features(ByteWriter& w, const ScanFeatures& f) {
  w.str(f.scan_id);
  w.u64(f.size());
  // Descriptors that are bytes (OpenCV's SIFT, see compact_descriptors) stay bytes; any
  // other descriptor is written as f32.
  const cv::Mat d = compact_descriptors(f.descriptors);
  assert(d.rows == 0 || d.cols == kDescriptorLength);
  const bool bytes = d.type() == CV_8U;
  w.u8(static_cast<std::uint8_t>(bytes ? DescriptorEncoding::kU8 : DescriptorEncoding::kF32));
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) {
      if (bytes) {
        w.u8(d.at<std::uint8_t>(r, c));
      } else {
        w.f32(d.at<float>(r, c));
      }
    }
  }
  for (std::size_t i = 0; i < f.size(); ++i) {
    w.f32(f.pixels[i].x());
    w.f32(f.pixels[i].y());
    w.u16(f.image_index[i]);
    w.u8(f.has_position[i]);
    for (int a = 0; a < 3; ++a) w.f32(f.positions[i][a]);
  }
}

ScanFeatures read_features(ByteReader& rd, const std::string& who) {
  ScanFeatures f;
  f.scan_id = rd.str();
  const std::uint64_t n = rd.u64();
  const auto encoding = static_cast<DescriptorEncoding>(rd.u8());
  if (encoding != DescriptorEncoding::kU8 && encoding != DescriptorEncoding::kF32) {
    invalid(who + ": unknown descriptor encoding " + std::to_string(static_cast<int>(encoding)));
  }
  const std::size_t per_row =
      kDescriptorLength * (encoding == DescriptorEncoding::kU8 ? 1 : 4) + 4 + 4 + 2 + 1 + 12;
  if (n > rd.remaining() / per_row) invalid(who + ": keypoint count exceeds the payload");
  const auto rows = static_cast<int>(n);
  if (encoding == DescriptorEncoding::kU8) {
    f.descriptors.create(rows, kDescriptorLength, CV_8U);
    const std::span<const std::uint8_t> raw =
        rd.raw(static_cast<std::size_t>(rows) * kDescriptorLength);
    if (rows > 0) std::memcpy(f.descriptors.data, raw.data(), raw.size());
  } else {
    f.descriptors.create(rows, kDescriptorLength, CV_32F);
    for (int r = 0; r < rows; ++r) {
      float* row = f.descriptors.ptr<float>(r);
      for (int c = 0; c < kDescriptorLength; ++c) {
        row[c] = rd.f32();
        if (!std::isfinite(row[c])) invalid(who + ": descriptor not finite");
      }
    }
  }
  f.pixels.resize(n);
  f.image_index.resize(n);
  f.has_position.resize(n);
  f.positions.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float x = rd.f32();
    const float y = rd.f32();
    f.pixels[i] = {x, y};
    f.image_index[i] = rd.u16();
    f.has_position[i] = rd.u8();
    for (int a = 0; a < 3; ++a) f.positions[i][a] = rd.f32();
    if (f.has_position[i] > 1) invalid(who + ": keypoint " + std::to_string(i) + " flag not 0/1");
    if (!f.pixels[i].allFinite() || !f.positions[i].allFinite()) {
      invalid(who + ": keypoint " + std::to_string(i) + " not finite");
    }
  }
  return f;
}

void write_info(ByteWriter& w, const ModelScanInfo& s) {
  w.str(s.id);
  write_transform(w, s.T_model_robot);
  for (int a = 0; a < 3; ++a) w.f64(s.sensor_origin[a]);
  write_transform(w, s.T_odom_robot);
  w.u8(s.T_world_robot_true ? 1 : 0);
  if (s.T_world_robot_true) write_transform(w, *s.T_world_robot_true);
  w.u8(static_cast<std::uint8_t>(s.placement));
  w.u8(s.registration_trusted ? 1 : 0);
  w.u8(static_cast<std::uint8_t>(s.registration_reason));
  const RegistrationEvidence& e = s.registration;
  w.f64(e.similarity);
  w.u64(e.matches);
  w.u64(e.correspondences);
  w.u64(e.inliers);
  w.f64(e.inlier_rmse_m);
  w.f64(e.inlier_spread_m);
  w.f64(e.translation_std_m);
  w.f64(e.rotation_std_deg);
  w.f64(e.overlap);
  w.i32(e.ransac_iterations);
  w.i32(e.svd_iterations);
  w.u8(e.svd_converged ? 1 : 0);
  w.f64(s.odometry_disagreement.translation_m);
  w.f64(s.odometry_disagreement.rotation_deg);
}

ModelScanInfo read_info(ByteReader& rd, const std::string& who) {
  ModelScanInfo s;
  s.id = rd.str();
  s.T_model_robot = read_transform(rd, who + " pose");
  for (int a = 0; a < 3; ++a) s.sensor_origin[a] = rd.f64();
  if (!s.sensor_origin.allFinite()) invalid(who + ": sensor origin not finite");
  s.T_odom_robot = read_transform(rd, who + " odometry");
  if (rd.u8() != 0) s.T_world_robot_true = read_transform(rd, who + " true pose");
  const std::uint8_t placement = rd.u8();
  if (placement > static_cast<std::uint8_t>(TourPlacement::kOdometry)) {
    invalid(who + ": unknown placement " + std::to_string(placement));
  }
  s.placement = static_cast<TourPlacement>(placement);
  s.registration_trusted = rd.u8() != 0;
  const std::uint8_t reason = rd.u8();
  if (reason > static_cast<std::uint8_t>(RegistrationFailure::kLowOverlap)) {
    invalid(who + ": unknown registration reason " + std::to_string(reason));
  }
  s.registration_reason = static_cast<RegistrationFailure>(reason);
  RegistrationEvidence& e = s.registration;
  e.similarity = rd.f64();
  e.matches = rd.u64();
  e.correspondences = rd.u64();
  e.inliers = rd.u64();
  e.inlier_rmse_m = rd.f64();
  e.inlier_spread_m = rd.f64();
  e.translation_std_m = rd.f64();
  e.rotation_std_deg = rd.f64();
  e.overlap = rd.f64();
  e.ransac_iterations = rd.i32();
  e.svd_iterations = rd.i32();
  e.svd_converged = rd.u8() != 0;
  s.odometry_disagreement.translation_m = rd.f64();
  s.odometry_disagreement.rotation_deg = rd.f64();
  return s;
}

void write_match(ByteWriter& w, const MatchParams& m) {
  w.f64(m.ratio);
  w.u8(m.approximate ? 1 : 0);
  w.i32(m.approximate_from_rows);
  w.i32(m.kd_trees);
  w.i32(m.checks);
  w.u32(m.seed);
}

MatchParams read_match(ByteReader& rd) {
  MatchParams m;
  m.ratio = rd.f64();
  m.approximate = rd.u8() != 0;
  m.approximate_from_rows = rd.i32();
  m.kd_trees = rd.i32();
  m.checks = rd.i32();
  m.seed = rd.u32();
  return m;
}

void write_settings(ByteWriter& w, const ModelSettings& s) {
  const FeatureParams& f = s.features;
  w.i32(f.max_features_per_scan);
  w.i32(f.octave_layers);
  w.f64(f.contrast_threshold);
  w.f64(f.edge_threshold);
  w.f64(f.sigma);
  w.i32(f.sift_max_width_px);
  w.u8(static_cast<std::uint8_t>(f.depth.method));
  w.f64(f.depth.max_support_radius_px);
  w.f64(f.depth.colour_variance_floor);
  w.i32(f.rgbd_window_radius_px);
  w.f64(f.rgbd_surface_tolerance);
  w.f64(f.min_depth_m);
  w.u8(static_cast<std::uint8_t>(s.illumination.mode));
  w.f64(s.illumination.min_luma);
  w.f64(s.scan_cloud_voxel_m);
  const SimilarityIndexParams& x = s.similarity;
  w.i32(x.kd_trees);
  w.i32(x.checks);
  w.i32(x.neighbours);
  w.u64(x.shortlist);
  w.u32(x.seed);
  w.i32(x.max_indexed_per_scan);
  write_match(w, x.match);
}

ModelSettings read_settings(ByteReader& rd) {
  ModelSettings s;
  FeatureParams& f = s.features;
  f.max_features_per_scan = rd.i32();
  f.octave_layers = rd.i32();
  f.contrast_threshold = rd.f64();
  f.edge_threshold = rd.f64();
  f.sigma = rd.f64();
  f.sift_max_width_px = rd.i32();
  const std::uint8_t method = rd.u8();
  if (method > static_cast<std::uint8_t>(DepthInterpolation::kPlic)) {
    invalid("settings: unknown depth interpolation " + std::to_string(method));
  }
  f.depth.method = static_cast<DepthInterpolation>(method);
  f.depth.max_support_radius_px = rd.f64();
  f.depth.colour_variance_floor = rd.f64();
  f.rgbd_window_radius_px = rd.i32();
  f.rgbd_surface_tolerance = rd.f64();
  f.min_depth_m = rd.f64();
  const std::uint8_t mode = rd.u8();
  if (mode > static_cast<std::uint8_t>(IlluminationNormalisation::kChromaticity)) {
    invalid("settings: unknown illumination normalisation " + std::to_string(mode));
  }
  s.illumination.mode = static_cast<IlluminationNormalisation>(mode);
  s.illumination.min_luma = rd.f64();
  s.scan_cloud_voxel_m = rd.f64();
  SimilarityIndexParams& x = s.similarity;
  x.kd_trees = rd.i32();
  x.checks = rd.i32();
  x.neighbours = rd.i32();
  x.shortlist = rd.u64();
  x.seed = rd.u32();
  x.max_indexed_per_scan = rd.i32();
  x.match = read_match(rd);
  if (f.sift_max_width_px < 0 || f.max_features_per_scan < 0 || x.max_indexed_per_scan < 0 ||
      x.match.kd_trees < 1 || x.match.checks < 1 || f.octave_layers < 1 ||
      !(f.contrast_threshold >= 0.0) || !(f.sigma > 0.0) || f.rgbd_window_radius_px < 0 ||
      x.kd_trees < 1 || x.checks < 1 || x.neighbours < 1 || x.shortlist < 1 ||
      !(x.match.ratio > 0.0 && x.match.ratio <= 1.0)) {
    invalid("settings out of range");
  }
  return s;
}

// Runs a reader over its whole span, turning the reading errors into ModelFormatError.
template <typename Read>
auto read_all(std::span<const std::uint8_t> bytes, const std::string& who, Read read) {
  try {
    ByteReader rd(bytes);
    auto out = read(rd);
    if (rd.remaining() != 0) invalid(who + ": trailing bytes");
    return out;
  } catch (const ByteUnderflow& e) {
    invalid(who + ": bytes end inside a record (a count lies): " + e.what());
  } catch (const InvalidBytes& e) {
    invalid(e.what());
  }
}

ModelScan read_model_scan(ByteReader& rd, const std::string& who) {
  ModelScan out;
  out.info = read_info(rd, who);
  out.scan.features = read_features(rd, who);
  out.scan.points = read_cloud(rd, who);
  return out;
}

void write_model_scan(ByteWriter& w, const ModelScanInfo& info, const ReferenceScan& scan) {
  write_info(w, info);
  write_features(w, scan.features);
  write_cloud(w, scan.points);
}

}  // namespace

std::vector<std::uint8_t> serialise_settings(const ModelSettings& settings) {
  ByteWriter w;
  write_settings(w, settings);
  return std::move(w.bytes);
}

ModelSettings deserialise_settings(std::span<const std::uint8_t> bytes) {
  return read_all(bytes, "model settings", [](ByteReader& rd) { return read_settings(rd); });
}

std::vector<std::uint8_t> serialise_model_scan(const ModelScanInfo& info,
                                               const ReferenceScan& scan) {
  ByteWriter w;
  write_model_scan(w, info, scan);
  return std::move(w.bytes);
}

ModelScan deserialise_model_scan(std::span<const std::uint8_t> bytes) {
  return read_all(bytes, "model scan",
                  [](ByteReader& rd) { return read_model_scan(rd, "model scan"); });
}

std::vector<std::uint8_t> serialise_model(const ReferenceModel& model) {
  ByteWriter w;
  write_settings(w, model.settings());
  w.u64(model.size());
  for (std::size_t k = 0; k < model.size(); ++k) {
    write_model_scan(w, model.info(k), model.scans()[k]);
  }
  const std::vector<std::uint8_t> ndt = model.ndt().serialise();
  w.u64(ndt.size());
  w.raw(ndt);
  return frame(kMagic, kModelFormatVersion, w.bytes);
}

ReferenceModel deserialise_model(std::span<const std::uint8_t> bytes) {
  std::span<const std::uint8_t> payload;
  try {
    payload = unframe(bytes, kMagic, kModelFormatVersion, "reference model");
  } catch (const FrameError& e) {
    using Kind = ModelFormatError::Kind;
    switch (e.kind()) {
      case FrameError::Kind::kTruncated:
        throw ModelFormatError(Kind::kTruncated, e.what());
      case FrameError::Kind::kBadMagic:
        throw ModelFormatError(Kind::kBadMagic, e.what());
      case FrameError::Kind::kUnsupportedVersion:
        throw ModelFormatError(Kind::kUnsupportedVersion, e.what());
      case FrameError::Kind::kChecksumMismatch:
        throw ModelFormatError(Kind::kChecksumMismatch, e.what());
      case FrameError::Kind::kTrailing:
        throw ModelFormatError(Kind::kInvalid, e.what());
    }
    throw;
  }
  return read_all(payload, "reference model", [](ByteReader& rd) {
    ModelSettings settings = read_settings(rd);
    const std::uint64_t n = rd.u64();
    if (n > rd.remaining() / 64) invalid("scan count exceeds the payload");
    std::vector<ModelScanInfo> info;
    std::vector<ReferenceScan> scans;
    for (std::uint64_t k = 0; k < n; ++k) {
      ModelScan s = read_model_scan(rd, "scan " + std::to_string(k));
      info.push_back(std::move(s.info));
      scans.push_back(std::move(s.scan));
    }
    const std::uint64_t ndt_size = rd.u64();
    if (ndt_size != rd.remaining()) invalid("NDT size does not match the bytes left");
    ColourNdt ndt;
    try {
      ndt = ColourNdt::deserialise(rd.raw(static_cast<std::size_t>(ndt_size)));
    } catch (const NdtFormatError& e) {
      invalid(std::string("NDT: ") + e.what());
    }
    return ReferenceModel(settings, std::move(info), std::move(scans), std::move(ndt));
  });
}

}  // namespace patrol
