#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/scan/raw_scan.hpp"

namespace patrol {

/// The compact binary file of one laser sweep (docs/dataset-format.md): a 32-byte
/// little-endian header (magic, version, flags, counts, payload size, CRC-32 of the
/// payload), then the pan-tilt samples and the lines.
inline constexpr char kSweepMagic[8] = {'P', 'T', 'R', 'L', 'S', 'W', 'E', 'P'};
inline constexpr std::uint32_t kSweepVersion = 1;

/// The bytes of a sweep file for `sweep` (its lines and pan-tilt samples; the commanded
/// angles live in scan.json).
std::vector<std::uint8_t> encode_sweep(const RawSweep& sweep);

/// Decodes and validates a sweep file's bytes into sweep.lines and sweep.pantilt.
/// Throws DatasetError naming `file` and the offending field.
void decode_sweep(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file,
                  RawSweep& sweep);

}  // namespace patrol
