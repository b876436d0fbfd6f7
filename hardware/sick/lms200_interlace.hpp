#pragma once

// Assembly of an interlaced 0.25 deg scan. In the 100 deg / 0.25 deg variant the LMS 200
// measures at 1 deg steps per mirror revolution, each revolution shifted by 0.25 deg;
// with partial-scan output (mode 0x2A) each revolution arrives as its own 0xB0 telegram
// whose bits 11-12 give the shift (0, 0.25, 0.5, 0.75 deg). Partial k holds the beams at
// first + 0.25 k + i deg, i.e. index 4 i + k of the complete scan.

#include <cstdint>
#include <optional>
#include <vector>

#include "hardware/sick/lms200_reply.hpp"

namespace patrol::sick {

struct AssembledScan {
  std::vector<Measurement> values;  ///< the complete scan, variant.beam_count() beams
  Units units = Units::kMillimetres;
  DeviceStatus status;         ///< status of the last partial
  double first_stamp_s = 0.0;  ///< arrival time of the first partial (caller's clock)
  double last_stamp_s = 0.0;   ///< arrival time of the last partial
};

/// Collects partial scans into complete ones. A cycle starts at partial 0 (assumed, not
/// verified on hardware: see docs/protocols.md) and needs 1, 2, 3 each once, in any order,
/// with the counts the variant implies and the same units; anything else abandons the
/// cycle, counted, so a scan is never silently made of two revolutions' leftovers.
class InterlaceAssembler {
 public:
  /// Precondition: variant.supported(); with a step above 0.25 deg every scan is complete
  /// and passes through.
  explicit InterlaceAssembler(Variant variant);

  /// Adds one 0xB0 scan received at `stamp_s`; returns a complete scan when one is done.
  /// A complete 0.25 deg scan (all beams in one telegram) also passes through.
  std::optional<AssembledScan> add(const ScanReply& scan, double stamp_s);

  /// Expected count of partial k (0..3): one more beam at offset 0 than at the others.
  std::size_t partial_count(int k) const;
  std::uint64_t dropped_partials() const { return dropped_partials_; }
  std::uint64_t assembled() const { return assembled_; }

 private:
  void drop_cycle();

  Variant variant_;
  std::optional<AssembledScan> current_;
  unsigned seen_mask_ = 0;  ///< bit k set once partial k is in current_
  std::uint64_t dropped_partials_ = 0;
  std::uint64_t assembled_ = 0;
};

}  // namespace patrol::sick
