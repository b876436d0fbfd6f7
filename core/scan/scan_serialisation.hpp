#pragma once

// The byte form of a Scan (docs/dataset-format.md, "stored scans"): the envelope of
// core/serialisation/framed_bytes.hpp around the scan's poses, its cloud with colours and
// scalar fields, and its images (colour as PNG, lossless; RGB-D depth as raw f32). The
// daemon keeps acquired scans in this form until a model is built from them.

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/scan/scan.hpp"

namespace patrol {

/// Bytes that are not a scan this build can read; the message names the problem.
class ScanFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The version serialise_scan writes and deserialise_scan reads.
inline constexpr std::uint32_t kScanFormatVersion = 1;

/// deserialise_scan(serialise_scan(s)) equals s (images pixel for pixel).
std::vector<std::uint8_t> serialise_scan(const Scan& scan);
Scan deserialise_scan(std::span<const std::uint8_t> bytes);

}  // namespace patrol
