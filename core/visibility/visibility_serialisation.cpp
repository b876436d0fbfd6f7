// The byte form of a VisibilityMap (docs/visibility.md, "Byte format"): little-endian,
// versioned, CRC-32 over the payload; voxels in key order with delta-coded keys and
// LEB128 counts, so a free voxel costs about three bytes.

#include <bit>
#include <boost/crc.hpp>
#include <cstring>
#include <string>

#include "core/visibility/visibility_map.hpp"

namespace patrol {
namespace {

constexpr char kMagic[4] = {'P', 'V', 'I', 'S'};
constexpr std::size_t kHeaderSize = 4 + 4 + 8 + 4;  // magic, version, payload size, CRC

using Kind = VisibilityFormatError::Kind;

[[noreturn]] void fail(Kind kind, const std::string& what) {
  throw VisibilityFormatError(kind, "visibility map: " + what);
}

struct ByteSink {
  std::vector<std::uint8_t> bytes;
  void fixed(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void f64(double v) { fixed(std::bit_cast<std::uint64_t>(v), 8); }
  // LEB128: 7 bits a byte, high bit set on all but the last.
  void varint(std::uint64_t v) {
    while (v >= 0x80) {
      bytes.push_back(static_cast<std::uint8_t>(v | 0x80));
      v >>= 7;
    }
    bytes.push_back(static_cast<std::uint8_t>(v));
  }
};

class ByteSource {
 public:
  explicit ByteSource(std::span<const std::uint8_t> b) : b_(b) {}
  std::uint64_t fixed(int n) {
    if (b_.size() - pos_ < static_cast<std::size_t>(n)) {
      fail(Kind::kInvalid, "payload ends inside a field (its size field lies)");
    }
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= std::uint64_t{b_[pos_++]} << (8 * i);
    return v;
  }
  double f64() { return std::bit_cast<double>(fixed(8)); }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const auto byte = static_cast<std::uint8_t>(fixed(1));
      v |= std::uint64_t{byte & 0x7FU} << shift;
      if ((byte & 0x80U) == 0) return v;
    }
    fail(Kind::kInvalid, "a variable-length number runs over 64 bits");
  }
  std::size_t remaining() const { return b_.size() - pos_; }

 private:
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
};

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

std::uint16_t count16(std::uint64_t v, const std::string& which) {
  if (v > 0xFFFF) fail(Kind::kInvalid, which + ": count above 65535");
  return static_cast<std::uint16_t>(v);
}

}  // namespace

std::vector<std::uint8_t> VisibilityMap::serialise() const {
  ByteSink w;
  const VisibilityParams& p = params_;
  w.f64(p.voxel_size);
  w.f64(p.max_range_m);
  w.f64(p.ray_dedupe_m);
  w.fixed(p.min_observations, 4);
  w.fixed(p.occupied_min_hits, 4);
  w.f64(p.occupied_min_fraction);
  w.fixed(scans_, 8);
  w.fixed(rays_, 8);
  const auto all = voxels();
  w.fixed(all.size(), 8);
  std::uint64_t previous = 0;
  for (const auto& [voxel, c] : all) {
    const std::uint64_t key = ndt_detail::pack(voxel);
    w.varint(key - previous);  // keys ascend: the first is its own delta from 0
    previous = key;
    w.varint(c.passes);
    w.varint(c.hits);
    if (c.hits > 0) w.fixed(c.hit_directions, 4);
  }

  ByteSink out;
  for (char ch : kMagic) out.bytes.push_back(static_cast<std::uint8_t>(ch));
  out.fixed(kFormatVersion, 4);
  out.fixed(w.bytes.size(), 8);
  out.fixed(crc32(w.bytes), 4);
  out.bytes.insert(out.bytes.end(), w.bytes.begin(), w.bytes.end());
  return std::move(out.bytes);
}

VisibilityMap VisibilityMap::deserialise(std::span<const std::uint8_t> bytes) {
  if (bytes.size() < kHeaderSize) {
    fail(Kind::kTruncated, std::to_string(bytes.size()) + " bytes, shorter than the " +
                               std::to_string(kHeaderSize) + "-byte header");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) {
    fail(Kind::kBadMagic, "bytes do not start with \"PVIS\"");
  }
  ByteSource header(bytes.subspan(4, kHeaderSize - 4));
  const auto version = static_cast<std::uint32_t>(header.fixed(4));
  if (version != kFormatVersion) {
    fail(Kind::kUnsupportedVersion, "format version " + std::to_string(version) +
                                        ", this build reads version " +
                                        std::to_string(kFormatVersion));
  }
  const std::uint64_t size = header.fixed(8);
  const auto crc = static_cast<std::uint32_t>(header.fixed(4));
  const std::size_t present = bytes.size() - kHeaderSize;
  if (present < size) {
    fail(Kind::kTruncated, "payload of " + std::to_string(size) + " bytes announced, " +
                               std::to_string(present) + " present");
  }
  if (present > size) fail(Kind::kInvalid, "trailing bytes after the payload");
  const std::span<const std::uint8_t> payload = bytes.subspan(kHeaderSize);
  if (crc32(payload) != crc) fail(Kind::kChecksumMismatch, "CRC-32 mismatch, bytes corrupted");

  ByteSource r(payload);
  VisibilityParams p;
  p.voxel_size = r.f64();
  p.max_range_m = r.f64();
  p.ray_dedupe_m = r.f64();
  p.min_observations = static_cast<std::uint32_t>(r.fixed(4));
  p.occupied_min_hits = static_cast<std::uint32_t>(r.fixed(4));
  p.occupied_min_fraction = r.f64();
  try {
    validate(p);
  } catch (const std::invalid_argument& e) {
    fail(Kind::kInvalid, std::string("bad parameters: ") + e.what());
  }
  VisibilityMap map(p);
  map.scans_ = static_cast<std::size_t>(r.fixed(8));
  map.rays_ = static_cast<std::size_t>(r.fixed(8));
  const std::uint64_t n = r.fixed(8);
  if (n > r.remaining() / 3) fail(Kind::kInvalid, "voxel count exceeds the payload");
  map.voxels_ = ndt_detail::FlatCellMap<VoxelCounts>(static_cast<std::size_t>(n));
  std::uint64_t key = 0;
  bool inserted = false;
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::string which = "voxel " + std::to_string(i);
    const std::uint64_t delta = r.varint();
    if (i > 0 && delta == 0) fail(Kind::kInvalid, which + ": key repeated");
    if (delta > ndt_detail::kEmptyKey - 1 - key) fail(Kind::kInvalid, which + ": key overflows");
    key += delta;
    if (key >> (3 * ndt_detail::kKeyBits) != 0) fail(Kind::kInvalid, which + ": key out of range");
    VoxelCounts c;
    c.passes = count16(r.varint(), which);
    c.hits = count16(r.varint(), which);
    if (c.hits > 0) c.hit_directions = static_cast<std::uint32_t>(r.fixed(4));
    if (c.passes == 0 && c.hits == 0) fail(Kind::kInvalid, which + ": never observed");
    if ((c.hits > 0) != (c.hit_directions != 0)) {
      fail(Kind::kInvalid, which + ": hit directions disagree with the hit count");
    }
    map.voxels_.find_or_insert(key, c, inserted);
  }
  if (r.remaining() != 0) fail(Kind::kInvalid, "bytes left after the last voxel");
  return map;
}

}  // namespace patrol
