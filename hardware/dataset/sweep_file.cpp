#include "hardware/dataset/sweep_file.hpp"

#include <bit>
#include <boost/crc.hpp>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#include "hardware/dataset/dataset.hpp"

namespace patrol {
namespace {

// The format is little-endian; byte-copying host values is only right on such hosts.
static_assert(std::endian::native == std::endian::little, "sweep files need a little-endian host");

constexpr std::size_t kHeaderBytes = 32;
constexpr std::uint32_t kFlagObjectIds = 1U;
/// No real scanner has more beams per line (LMS 200: 401 at 0.25 deg, 361 at 0.5 deg);
/// the bound keeps a corrupt count from allocating gigabytes.
constexpr std::uint32_t kMaxBeams = 10000;

std::uint32_t crc32(const std::uint8_t* data, std::size_t n) {
  boost::crc_32_type crc;
  crc.process_bytes(data, n);
  return crc.checksum();
}

class Writer {
 public:
  template <class T>
  void put(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  template <class T>
  void put_array(const std::vector<T>& v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(v.data());
    bytes.insert(bytes.end(), p, p + v.size() * sizeof(T));
  }
  std::vector<std::uint8_t> bytes;
};

class Reader {
 public:
  Reader(const std::vector<std::uint8_t>& bytes, std::size_t begin,
         const std::filesystem::path& file)
      : bytes_(bytes), pos_(begin), file_(file) {}
  template <class T>
  T get(const std::string& field) {
    need(sizeof(T), field);
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  template <class T>
  void get_array(std::vector<T>& v, std::size_t n, const std::string& field) {
    need(n * sizeof(T), field);
    v.resize(n);
    std::memcpy(v.data(), bytes_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
  }
  std::size_t pos() const { return pos_; }

 private:
  void need(std::size_t n, const std::string& field) const {
    if (pos_ + n > bytes_.size()) {
      throw DatasetError(file_, field, "file ends early (truncated)");
    }
  }
  const std::vector<std::uint8_t>& bytes_;
  std::size_t pos_;
  const std::filesystem::path& file_;
};

std::string hex(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

}  // namespace

std::vector<std::uint8_t> encode_sweep(const RawSweep& sweep) {
  bool ids = !sweep.lines.empty();
  for (const LaserLine& l : sweep.lines) ids = ids && !l.object_id.empty();

  Writer payload;
  for (const PanTiltSample& s : sweep.pantilt) {
    payload.put(s.stamp_s);
    payload.put(s.pan_deg);
    payload.put(s.tilt_deg);
  }
  for (const LaserLine& l : sweep.lines) {
    payload.put(l.stamp_s);
    payload.put(l.first_angle_deg);
    payload.put(l.step_deg);
    payload.put(static_cast<std::uint32_t>(l.size()));
    payload.put_array(l.range_mm);
    payload.put_array(l.no_return);
    if (ids) payload.put_array(l.object_id);
  }

  Writer file;
  file.bytes.insert(file.bytes.end(), kSweepMagic, kSweepMagic + 8);
  file.put(kSweepVersion);
  file.put(ids ? kFlagObjectIds : 0U);
  file.put(static_cast<std::uint32_t>(sweep.lines.size()));
  file.put(static_cast<std::uint32_t>(sweep.pantilt.size()));
  file.put(static_cast<std::uint32_t>(payload.bytes.size()));
  file.put(crc32(payload.bytes.data(), payload.bytes.size()));
  file.bytes.insert(file.bytes.end(), payload.bytes.begin(), payload.bytes.end());
  return file.bytes;
}

void decode_sweep(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file,
                  RawSweep& sweep) {
  if (bytes.size() < kHeaderBytes)
    throw DatasetError(file, "header", "file ends early (truncated)");
  if (std::memcmp(bytes.data(), kSweepMagic, 8) != 0) {
    throw DatasetError(file, "magic", "not a sweep file (expected \"PTRLSWEP\")");
  }
  Reader h(bytes, 8, file);
  const auto version = h.get<std::uint32_t>("version");
  if (version != kSweepVersion) {
    throw DatasetError(file, "version",
                       "unsupported version " + std::to_string(version) + " (this build reads " +
                           std::to_string(kSweepVersion) + ")");
  }
  const auto flags = h.get<std::uint32_t>("flags");
  if ((flags & ~kFlagObjectIds) != 0) throw DatasetError(file, "flags", "unknown flag bits set");
  const auto line_count = h.get<std::uint32_t>("line_count");
  const auto sample_count = h.get<std::uint32_t>("sample_count");
  const auto payload_bytes = h.get<std::uint32_t>("payload_bytes");
  const auto stored_crc = h.get<std::uint32_t>("crc32");
  if (bytes.size() != kHeaderBytes + payload_bytes) {
    throw DatasetError(file, "payload_bytes",
                       "header says " + std::to_string(payload_bytes) +
                           " payload bytes, file has " +
                           std::to_string(bytes.size() - kHeaderBytes) +
                           (bytes.size() < kHeaderBytes + payload_bytes ? " (truncated)" : ""));
  }
  const std::uint32_t crc = crc32(bytes.data() + kHeaderBytes, payload_bytes);
  if (crc != stored_crc) {
    throw DatasetError(file, "crc32",
                       "checksum mismatch: stored " + hex(stored_crc) + ", computed " + hex(crc) +
                           " (the file is corrupted)");
  }

  Reader r(bytes, kHeaderBytes, file);
  sweep.pantilt.clear();
  sweep.lines.clear();
  for (std::uint32_t i = 0; i < sample_count; ++i) {
    const std::string f = "pantilt[" + std::to_string(i) + "]";
    PanTiltSample s;
    s.stamp_s = r.get<double>(f + ".stamp_s");
    s.pan_deg = r.get<double>(f + ".pan_deg");
    s.tilt_deg = r.get<double>(f + ".tilt_deg");
    if (!std::isfinite(s.stamp_s) || !std::isfinite(s.pan_deg) || !std::isfinite(s.tilt_deg))
      throw DatasetError(file, f, "not a finite number");
    if (i > 0 && s.stamp_s < sweep.pantilt.back().stamp_s)
      throw DatasetError(file, f + ".stamp_s", "earlier than the sample before it");
    sweep.pantilt.push_back(s);
  }
  for (std::uint32_t i = 0; i < line_count; ++i) {
    const std::string f = "lines[" + std::to_string(i) + "]";
    LaserLine l;
    l.stamp_s = r.get<double>(f + ".stamp_s");
    l.first_angle_deg = r.get<double>(f + ".first_angle_deg");
    l.step_deg = r.get<double>(f + ".step_deg");
    if (!std::isfinite(l.stamp_s) || !std::isfinite(l.first_angle_deg))
      throw DatasetError(file, f, "not a finite number");
    if (!(l.step_deg > 0.0 && l.step_deg < 10.0))
      throw DatasetError(file, f + ".step_deg", "must be in (0, 10) degrees");
    if (i > 0 && l.stamp_s < sweep.lines.back().stamp_s) {
      throw DatasetError(file, f + ".stamp_s", "earlier than the line before it");
    }
    const auto beams = r.get<std::uint32_t>(f + ".beams");
    if (beams > kMaxBeams) {
      throw DatasetError(file, f + ".beams",
                         std::to_string(beams) + " beams is more than any scanner has");
    }
    r.get_array(l.range_mm, beams, f + ".range_mm");
    r.get_array(l.no_return, beams, f + ".no_return");
    for (std::uint32_t b = 0; b < beams; ++b) {
      const auto code = static_cast<std::uint8_t>(l.no_return[b]);
      if (code > kNoReturnLast) {
        throw DatasetError(file, f + ".no_return[" + std::to_string(b) + "]",
                           "unknown reason code " + std::to_string(code));
      }
      if ((code == 0) != (l.range_mm[b] != 0)) {
        throw DatasetError(file, f + ".range_mm[" + std::to_string(b) + "]",
                           "a range must be given exactly when there is a return");
      }
    }
    if (flags & kFlagObjectIds) r.get_array(l.object_id, beams, f + ".object_id");
    sweep.lines.push_back(std::move(l));
  }
  if (r.pos() != bytes.size())
    throw DatasetError(file, "payload_bytes", "bytes left over after the last line");
}

}  // namespace patrol
