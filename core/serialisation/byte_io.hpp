#pragma once

// Little-endian byte writing and reading for the model formats of core (the reference
// model, docs/model-format.md). The bytes are the same on every machine; a reader never
// reads past its span.

#include <bit>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace patrol {

/// A read past the end of the bytes: the input is truncated or a count in it lies.
class ByteUnderflow : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Appends little-endian values to `bytes`.
class ByteWriter {
 public:
  void u8(std::uint8_t v) { bytes.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void i32(std::int32_t v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  void f64(double v) { u64(std::bit_cast<std::uint64_t>(v)); }
  /// A string as its u32 length and its bytes.
  void str(const std::string& s);
  void raw(std::span<const std::uint8_t> b) { bytes.insert(bytes.end(), b.begin(), b.end()); }

  std::vector<std::uint8_t> bytes;

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
};

/// Reads little-endian values from a span; throws ByteUnderflow at its end.
class ByteReader {
 public:
  explicit ByteReader(std::span<const std::uint8_t> b) : b_(b) {}
  std::uint8_t u8() { return static_cast<std::uint8_t>(le(1)); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(le(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(le(4)); }
  std::uint64_t u64() { return le(8); }
  std::int32_t i32() { return std::bit_cast<std::int32_t>(u32()); }
  float f32() { return std::bit_cast<float>(u32()); }
  double f64() { return std::bit_cast<double>(u64()); }
  /// A string written by ByteWriter::str.
  std::string str();
  /// The next `n` bytes as a span into the input.
  std::span<const std::uint8_t> raw(std::size_t n);
  std::size_t remaining() const { return b_.size() - pos_; }

 private:
  std::uint64_t le(int n);
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
};

/// CRC-32 (IEEE 802.3, as zlib and PNG) of `bytes`.
std::uint32_t crc32(std::span<const std::uint8_t> bytes);

}  // namespace patrol
