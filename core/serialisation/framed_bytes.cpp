#include "core/serialisation/framed_bytes.hpp"

#include <cstring>

#include "core/serialisation/byte_io.hpp"

namespace patrol {

std::vector<std::uint8_t> frame(const Magic& magic, std::uint32_t version,
                                std::span<const std::uint8_t> payload) {
  ByteWriter out;
  out.bytes.reserve(kFrameHeaderSize + payload.size());
  for (const char c : magic) out.u8(static_cast<std::uint8_t>(c));
  out.u32(version);
  out.u64(payload.size());
  out.u32(crc32(payload));
  out.raw(payload);
  return std::move(out.bytes);
}

std::span<const std::uint8_t> unframe(std::span<const std::uint8_t> bytes, const Magic& magic,
                                      std::uint32_t version, const std::string& what) {
  using Kind = FrameError::Kind;
  if (bytes.size() < kFrameHeaderSize) {
    throw FrameError(Kind::kTruncated, what + ": " + std::to_string(bytes.size()) +
                                           " bytes, shorter than the " +
                                           std::to_string(kFrameHeaderSize) + "-byte header");
  }
  if (std::memcmp(bytes.data(), magic.data(), magic.size()) != 0) {
    throw FrameError(Kind::kBadMagic, what + ": bytes do not start with \"" +
                                          std::string(magic.data(), magic.size()) + "\"");
  }
  ByteReader header(bytes.subspan(magic.size(), kFrameHeaderSize - magic.size()));
  const std::uint32_t found = header.u32();
  if (found != version) {
    throw FrameError(Kind::kUnsupportedVersion, what + ": format version " + std::to_string(found) +
                                                    ", this build reads version " +
                                                    std::to_string(version));
  }
  const std::uint64_t size = header.u64();
  const std::uint32_t crc = header.u32();
  const std::size_t present = bytes.size() - kFrameHeaderSize;
  if (present < size) {
    throw FrameError(Kind::kTruncated, what + ": payload of " + std::to_string(size) +
                                           " bytes announced, " + std::to_string(present) +
                                           " present");
  }
  if (present > size)
    throw FrameError(Kind::kTrailing, what + ": trailing bytes after the payload");
  const std::span<const std::uint8_t> payload = bytes.subspan(kFrameHeaderSize);
  if (crc32(payload) != crc) {
    throw FrameError(Kind::kChecksumMismatch, what + ": CRC-32 mismatch, bytes corrupted");
  }
  return payload;
}

}  // namespace patrol
