// The byte form of a ColourNdt (docs/ndt.md, "Byte format"): little-endian, versioned,
// CRC-32 over the payload.

#include <Eigen/Cholesky>
#include <bit>
#include <boost/crc.hpp>
#include <cmath>
#include <cstring>
#include <string>

#include "core/ndt/colour_ndt.hpp"

namespace patrol {
namespace {

constexpr char kMagic[4] = {'P', 'N', 'D', 'T'};
constexpr std::size_t kHeaderSize = 4 + 4 + 8 + 4;  // magic, version, payload size, CRC

class Writer {
 public:
  void u8(std::uint8_t v) { bytes.push_back(v); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void i32(std::int32_t v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  void vec(const Eigen::Vector3f& v) {
    for (int i = 0; i < 3; ++i) f32(v[i]);
  }
  // A symmetric matrix as its upper triangle: xx xy xz yy yz zz.
  void sym(const Eigen::Matrix3f& m) {
    for (int r = 0; r < 3; ++r) {
      for (int c = r; c < 3; ++c) f32(m(r, c));
    }
  }
  std::vector<std::uint8_t> bytes;

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  std::uint8_t u8() { return static_cast<std::uint8_t>(le(1)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(le(4)); }
  std::uint64_t u64() { return le(8); }
  std::int32_t i32() { return std::bit_cast<std::int32_t>(u32()); }
  float f32() { return std::bit_cast<float>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  Eigen::Vector3f vec() {
    Eigen::Vector3f v;
    for (int i = 0; i < 3; ++i) v[i] = f32();
    return v;
  }
  Eigen::Matrix3f sym() {
    Eigen::Matrix3f m;
    for (int r = 0; r < 3; ++r) {
      for (int c = r; c < 3; ++c) m(r, c) = m(c, r) = f32();
    }
    return m;
  }
  std::size_t remaining() const { return b_.size() - pos_; }

 private:
  std::uint64_t le(int n) {
    if (remaining() < static_cast<std::size_t>(n)) {
      throw NdtFormatError(NdtFormatError::Kind::kInvalid,
                           "NDT model: payload ends inside a record (its size field lies)");
    }
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= std::uint64_t{b_[pos_++]} << (8 * i);
    return v;
  }
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
};

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

[[noreturn]] void invalid(const std::string& what) {
  throw NdtFormatError(NdtFormatError::Kind::kInvalid, "NDT model: " + what);
}

bool positive_definite(const Eigen::Matrix3f& m) {
  if (!m.allFinite()) return false;
  return m.cast<double>().llt().info() == Eigen::Success;
}

}  // namespace

std::vector<std::uint8_t> ColourNdt::serialise() const {
  Writer w;
  const NdtParams& p = params_;
  w.f64(p.cell_size);
  w.u32(p.min_points);
  w.u8(p.split ? 1 : 0);
  w.u8(static_cast<std::uint8_t>(p.split_criterion));
  w.f64(p.split_threshold);
  w.u8(p.colour ? 1 : 0);
  w.u8(p.colour_split ? 1 : 0);
  w.u8(static_cast<std::uint8_t>(p.colour_split_criterion));
  w.f64(p.colour_split_threshold);
  w.u32(p.max_split_depth);
  w.f64(p.spatial_noise_sigma);
  w.f64(p.colour_noise_sigma);
  w.f64(p.max_eigenvalue_ratio);
  w.u8(static_cast<std::uint8_t>(p.query.neighbours));
  w.u8(static_cast<std::uint8_t>(p.query.distance));
  w.f64(p.query.spatial_tolerance);
  w.f64(p.query.colour_tolerance);
  w.u64(gaussians_.size());
  for (const NdtGaussian& g : gaussians_) {
    w.i32(g.cell.x);
    w.i32(g.cell.y);
    w.i32(g.cell.z);
    w.u32(g.point_count);
    w.vec(g.mean);
    w.sym(g.covariance);
    w.vec(g.extent_low);
    w.vec(g.extent_high);
    w.vec(g.box_low);
    w.vec(g.box_high);
    w.f32(g.across_half_width);
    w.u32(g.colour_point_count);
    if (g.has_colour()) {
      w.vec(g.colour_mean);
      w.sym(g.colour_covariance);
    }
  }

  Writer out;
  for (char c : kMagic) out.u8(static_cast<std::uint8_t>(c));
  out.u32(kFormatVersion);
  out.u64(w.bytes.size());
  out.u32(crc32(w.bytes));
  out.bytes.insert(out.bytes.end(), w.bytes.begin(), w.bytes.end());
  return std::move(out.bytes);
}

ColourNdt ColourNdt::deserialise(std::span<const std::uint8_t> bytes) {
  using Kind = NdtFormatError::Kind;
  if (bytes.size() < kHeaderSize) {
    throw NdtFormatError(Kind::kTruncated, "NDT model: " + std::to_string(bytes.size()) +
                                               " bytes, shorter than the " +
                                               std::to_string(kHeaderSize) + "-byte header");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    throw NdtFormatError(Kind::kBadMagic, "NDT model: bytes do not start with \"PNDT\"");
  }
  Reader header(bytes.subspan(4, kHeaderSize - 4));
  const std::uint32_t version = header.u32();
  if (version != kFormatVersion) {
    throw NdtFormatError(Kind::kUnsupportedVersion,
                         "NDT model: format version " + std::to_string(version) +
                             ", this build reads version " + std::to_string(kFormatVersion));
  }
  const std::uint64_t size = header.u64();
  const std::uint32_t crc = header.u32();
  if (bytes.size() - kHeaderSize < size) {
    throw NdtFormatError(Kind::kTruncated,
                         "NDT model: payload of " + std::to_string(size) + " bytes announced, " +
                             std::to_string(bytes.size() - kHeaderSize) + " present");
  }
  if (bytes.size() - kHeaderSize > size) invalid("trailing bytes after the payload");
  const std::span<const std::uint8_t> payload = bytes.subspan(kHeaderSize);
  if (crc32(payload) != crc) {
    throw NdtFormatError(Kind::kChecksumMismatch, "NDT model: CRC-32 mismatch, bytes corrupted");
  }

  Reader r(payload);
  NdtParams p;
  p.cell_size = r.f64();
  p.min_points = r.u32();
  p.split = r.u8() != 0;
  p.split_criterion = static_cast<SplitCriterion>(r.u8());
  p.split_threshold = r.f64();
  p.colour = r.u8() != 0;
  p.colour_split = r.u8() != 0;
  p.colour_split_criterion = static_cast<SplitCriterion>(r.u8());
  p.colour_split_threshold = r.f64();
  p.max_split_depth = r.u32();
  p.spatial_noise_sigma = r.f64();
  p.colour_noise_sigma = r.f64();
  p.max_eigenvalue_ratio = r.f64();
  p.query.neighbours = static_cast<NeighbourCandidates>(r.u8());
  p.query.distance = static_cast<ScoreDistance>(r.u8());
  p.query.spatial_tolerance = r.f64();
  p.query.colour_tolerance = r.f64();
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    invalid(std::string("bad parameters: ") + e.what());
  }

  const std::uint64_t n = r.u64();
  constexpr std::size_t kMinRecord = 3 * 4 + 4 + 22 * 4 + 4;  // without colour
  if (n > r.remaining() / kMinRecord) invalid("Gaussian count exceeds the payload");
  std::vector<NdtGaussian> gaussians(static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < gaussians.size(); ++i) {
    NdtGaussian& g = gaussians[i];
    g.cell = {r.i32(), r.i32(), r.i32()};
    g.point_count = r.u32();
    g.mean = r.vec();
    g.covariance = r.sym();
    g.extent_low = r.vec();
    g.extent_high = r.vec();
    g.box_low = r.vec();
    g.box_high = r.vec();
    g.across_half_width = r.f32();
    g.colour_point_count = r.u32();
    if (g.has_colour()) {
      g.colour_mean = r.vec();
      g.colour_covariance = r.sym();
    } else {
      g.colour_mean.setZero();
      g.colour_covariance.setZero();
    }
    const std::string which = "Gaussian " + std::to_string(i) + ": ";
    if (!ndt_detail::in_key_range(g.cell)) invalid(which + "cell index out of range");
    if (i > 0 && ndt_detail::pack(g.cell) < ndt_detail::pack(gaussians[i - 1].cell)) {
      invalid(which + "cells out of order");
    }
    if (g.point_count < p.min_points || g.colour_point_count > g.point_count) {
      invalid(which + "point counts inconsistent");
    }
    if (!g.mean.allFinite() || !positive_definite(g.covariance)) {
      invalid(which + "mean not finite or covariance not positive definite");
    }
    const auto spans_mean = [](const Eigen::Vector3f& low, const Eigen::Vector3f& high) {
      return low.allFinite() && high.allFinite() && (low.array() <= 0.0F).all() &&
             (high.array() >= 0.0F).all();
    };
    if (!spans_mean(g.extent_low, g.extent_high) || !spans_mean(g.box_low, g.box_high) ||
        !(std::isfinite(g.across_half_width) && g.across_half_width >= 0.0F)) {
      invalid(which + "extents not finite or not around the mean");
    }
    if (g.has_colour() && (!g.colour_mean.allFinite() || !positive_definite(g.colour_covariance))) {
      invalid(which + "colour mean not finite or colour covariance not positive definite");
    }
  }
  if (r.remaining() != 0) invalid("bytes left after the last Gaussian");
  return ColourNdt(p, std::move(gaussians));
}

}  // namespace patrol
