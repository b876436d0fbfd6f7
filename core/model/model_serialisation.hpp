#pragma once

// The byte form of a ReferenceModel (docs/model-format.md): little-endian, versioned,
// CRC-32 over the payload. patrolctl writes it to a file; storage keeps the same bytes.

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/model/reference_model.hpp"

namespace patrol {

/// Bytes that are not a reference model this build can read.
class ModelFormatError : public std::runtime_error {
 public:
  enum class Kind { kBadMagic, kUnsupportedVersion, kTruncated, kChecksumMismatch, kInvalid };
  ModelFormatError(Kind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// The version serialise_model writes and deserialise_model reads.
inline constexpr std::uint32_t kModelFormatVersion = 1;

/// The model as bytes; deserialise_model(serialise_model(m)) equals m.
std::vector<std::uint8_t> serialise_model(const ReferenceModel& model);

/// One scan's features alone (the "features" record of docs/model-format.md, without the
/// model's header), for a store that keeps reference scans one by one.
std::vector<std::uint8_t> serialise_features(const ScanFeatures& features);
/// Reads serialise_features' bytes (no header, no checksum: the store guards them);
/// throws ModelFormatError naming the problem.
ScanFeatures deserialise_features(std::span<const std::uint8_t> bytes);

/// Reads serialise_model's bytes; throws ModelFormatError naming the problem (the embedded
/// NDT's own format errors are reported as kInvalid with its message).
ReferenceModel deserialise_model(std::span<const std::uint8_t> bytes);

}  // namespace patrol
