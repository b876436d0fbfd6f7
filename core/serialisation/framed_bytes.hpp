#pragma once

// The envelope every byte format of core shares: 4-byte magic, u32 version, u64 payload
// size, CRC-32 of the payload, then the payload. A store or a file keeps the envelope, so
// a reader can tell corrupt, truncated, foreign and newer bytes apart before it parses.

#include <array>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace patrol {

/// Why bytes were refused by unframe().
class FrameError : public std::runtime_error {
 public:
  enum class Kind { kTruncated, kBadMagic, kUnsupportedVersion, kChecksumMismatch, kTrailing };
  FrameError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

using Magic = std::array<char, 4>;

inline constexpr std::size_t kFrameHeaderSize = 4 + 4 + 8 + 4;  // magic, version, size, CRC

/// `payload` in the envelope.
std::vector<std::uint8_t> frame(const Magic& magic, std::uint32_t version,
                                std::span<const std::uint8_t> payload);

/// The payload of framed bytes of `version`; throws FrameError whose message starts with
/// `what` ("reference model", "scan") and names the problem.
std::span<const std::uint8_t> unframe(std::span<const std::uint8_t> bytes, const Magic& magic,
                                      std::uint32_t version, const std::string& what);

}  // namespace patrol
