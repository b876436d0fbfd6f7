#include "core/serialisation/byte_io.hpp"

#include <boost/crc.hpp>

namespace patrol {

void ByteWriter::str(const std::string& s) {
  u32(static_cast<std::uint32_t>(s.size()));
  for (const char c : s) u8(static_cast<std::uint8_t>(c));
}

std::string ByteReader::str() {
  const std::uint32_t n = u32();
  const std::span<const std::uint8_t> b = raw(n);
  return {b.begin(), b.end()};
}

std::span<const std::uint8_t> ByteReader::raw(std::size_t n) {
  if (remaining() < n) {
    throw ByteUnderflow(std::to_string(n) + " bytes wanted at offset " + std::to_string(pos_) +
                        ", " + std::to_string(remaining()) + " left");
  }
  const std::span<const std::uint8_t> out = b_.subspan(pos_, n);
  pos_ += n;
  return out;
}

std::uint64_t ByteReader::le(int n) {
  const std::span<const std::uint8_t> b = raw(static_cast<std::size_t>(n));
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= std::uint64_t{b[static_cast<std::size_t>(i)]} << (8 * i);
  return v;
}

std::uint32_t crc32(std::span<const std::uint8_t> bytes) {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

}  // namespace patrol
