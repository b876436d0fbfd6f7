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

/// The parts of a model one by one (records of docs/model-format.md without the
/// envelope), for a store that keeps them apart and guards them itself. Each deserialise_*
/// throws ModelFormatError naming the problem.
std::vector<std::uint8_t> serialise_settings(const ModelSettings& settings);
ModelSettings deserialise_settings(std::span<const std::uint8_t> bytes);

/// One reference scan of a model: what the model knows of it, its features and kept cloud.
struct ModelScan {
  ModelScanInfo info;
  ReferenceScan scan;
};
std::vector<std::uint8_t> serialise_model_scan(const ModelScanInfo& info,
                                               const ReferenceScan& scan);
ModelScan deserialise_model_scan(std::span<const std::uint8_t> bytes);

/// Reads serialise_model's bytes; throws ModelFormatError naming the problem (the embedded
/// NDT's own format errors are reported as kInvalid with its message).
ReferenceModel deserialise_model(std::span<const std::uint8_t> bytes);

}  // namespace patrol
