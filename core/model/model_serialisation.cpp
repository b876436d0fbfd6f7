// The byte form of a ReferenceModel (docs/model-format.md).

#include "core/model/model_serialisation.hpp"

#include <cassert>
#include <cmath>
#include <cstring>

#include "core/serialisation/byte_io.hpp"

namespace patrol {
namespace {

constexpr char kMagic[4] = {'P', 'M', 'D', 'L'};
constexpr std::size_t kHeaderSize = 4 + 4 + 8 + 4;  // magic, version, payload size, CRC
constexpr int kDescriptorLength = 128;              // SIFT
enum class DescriptorEncoding : std::uint8_t { kU8 = 0, kF32 = 1 };

[[noreturn]] void invalid(const std::string& what) {
  throw ModelFormatError(ModelFormatError::Kind::kInvalid, "reference model: " + what);
}

void write_transform(ByteWriter& w, const Transform& T) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) w.f64(T.linear()(r, c));
  }
  for (int r = 0; r < 3; ++r) w.f64(T.translation()[r]);
}

Transform read_transform(ByteReader& rd, const std::string& what) {
  Transform T = Transform::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = rd.f64();
  }
  for (int r = 0; r < 3; ++r) T.translation()[r] = rd.f64();
  const Eigen::Matrix3d R = T.linear();
  if (!T.matrix().allFinite() || !(R.transpose() * R).isIdentity(1e-6) || R.determinant() < 0.0) {
    invalid(what + " is not a rigid transform");
  }
  return T;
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

void write_cloud(ByteWriter& w, const PointCloud& c) {
  w.u64(c.size());
  w.u8(c.has_colour() ? 1 : 0);
  for (const auto& p : c.positions) {
    for (int a = 0; a < 3; ++a) w.f32(p[a]);
  }
  if (!c.has_colour()) return;
  for (std::size_t i = 0; i < c.size(); ++i) {
    w.u8(c.colours[i].r);
    w.u8(c.colours[i].g);
    w.u8(c.colours[i].b);
    w.u8(c.colour_valid[i]);
  }
}

PointCloud read_cloud(ByteReader& rd, const std::string& who) {
  PointCloud c;
  const std::uint64_t n = rd.u64();
  const bool colour = rd.u8() != 0;
  if (n > rd.remaining() / (colour ? 16 : 12)) invalid(who + ": point count exceeds the payload");
  c.positions.resize(n);
  for (auto& p : c.positions) {
    for (int a = 0; a < 3; ++a) p[a] = rd.f32();
    if (!p.allFinite()) invalid(who + ": point not finite");
  }
  if (colour) {
    c.colours.resize(n);
    c.colour_valid.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      c.colours[i] = {rd.u8(), rd.u8(), rd.u8()};
      c.colour_valid[i] = rd.u8();
    }
  }
  return c;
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

}  // namespace

std::vector<std::uint8_t> serialise_features(const ScanFeatures& features) {
  ByteWriter w;
  write_features(w, features);
  return std::move(w.bytes);
}

ScanFeatures deserialise_features(std::span<const std::uint8_t> bytes) {
  try {
    ByteReader rd(bytes);
    ScanFeatures f = read_features(rd, "features");
    if (rd.remaining() != 0) invalid("features: trailing bytes");
    return f;
  } catch (const ByteUnderflow& e) {
    invalid(std::string("features: bytes end inside a record: ") + e.what());
  }
}

std::vector<std::uint8_t> serialise_model(const ReferenceModel& model) {
  ByteWriter w;
  write_settings(w, model.settings());
  w.u64(model.size());
  for (std::size_t k = 0; k < model.size(); ++k) {
    write_info(w, model.info(k));
    write_features(w, model.scans()[k].features);
    write_cloud(w, model.scans()[k].points);
  }
  const std::vector<std::uint8_t> ndt = model.ndt().serialise();
  w.u64(ndt.size());
  w.raw(ndt);

  ByteWriter out;
  for (const char c : kMagic) out.u8(static_cast<std::uint8_t>(c));
  out.u32(kModelFormatVersion);
  out.u64(w.bytes.size());
  out.u32(crc32(w.bytes));
  out.raw(w.bytes);
  return std::move(out.bytes);
}

ReferenceModel deserialise_model(std::span<const std::uint8_t> bytes) {
  using Kind = ModelFormatError::Kind;
  if (bytes.size() < kHeaderSize) {
    throw ModelFormatError(Kind::kTruncated, "reference model: " + std::to_string(bytes.size()) +
                                                 " bytes, shorter than the " +
                                                 std::to_string(kHeaderSize) + "-byte header");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    throw ModelFormatError(Kind::kBadMagic, "reference model: bytes do not start with \"PMDL\"");
  }
  ByteReader header(bytes.subspan(4, kHeaderSize - 4));
  const std::uint32_t version = header.u32();
  if (version != kModelFormatVersion) {
    throw ModelFormatError(Kind::kUnsupportedVersion,
                           "reference model: format version " + std::to_string(version) +
                               ", this build reads version " + std::to_string(kModelFormatVersion));
  }
  const std::uint64_t size = header.u64();
  const std::uint32_t crc = header.u32();
  if (bytes.size() - kHeaderSize < size) {
    throw ModelFormatError(Kind::kTruncated, "reference model: payload of " + std::to_string(size) +
                                                 " bytes announced, " +
                                                 std::to_string(bytes.size() - kHeaderSize) +
                                                 " present");
  }
  if (bytes.size() - kHeaderSize > size) invalid("trailing bytes after the payload");
  const std::span<const std::uint8_t> payload = bytes.subspan(kHeaderSize);
  if (crc32(payload) != crc) {
    throw ModelFormatError(Kind::kChecksumMismatch,
                           "reference model: CRC-32 mismatch, bytes corrupted");
  }

  try {
    ByteReader rd(payload);
    ModelSettings settings = read_settings(rd);
    const std::uint64_t n = rd.u64();
    if (n > rd.remaining() / 64) invalid("scan count exceeds the payload");
    std::vector<ModelScanInfo> info;
    std::vector<ReferenceScan> scans;
    for (std::uint64_t k = 0; k < n; ++k) {
      const std::string who = "scan " + std::to_string(k);
      info.push_back(read_info(rd, who));
      ReferenceScan s;
      s.features = read_features(rd, who);
      s.points = read_cloud(rd, who);
      scans.push_back(std::move(s));
    }
    const std::uint64_t ndt_size = rd.u64();
    if (ndt_size != rd.remaining()) invalid("NDT size does not match the bytes left");
    ColourNdt ndt;
    try {
      ndt = ColourNdt::deserialise(rd.raw(static_cast<std::size_t>(ndt_size)));
    } catch (const NdtFormatError& e) {
      invalid(std::string("NDT: ") + e.what());
    }
    return {std::move(settings), std::move(info), std::move(scans), std::move(ndt)};
  } catch (const ByteUnderflow& e) {
    invalid(std::string("payload ends inside a record (a count lies): ") + e.what());
  }
}

}  // namespace patrol
