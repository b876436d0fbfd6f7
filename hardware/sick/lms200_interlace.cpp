#include "hardware/sick/lms200_interlace.hpp"

#include <bit>
#include <cassert>

namespace patrol::sick {

InterlaceAssembler::InterlaceAssembler(Variant variant) : variant_(variant) {
  assert(variant.supported());
}

std::size_t InterlaceAssembler::partial_count(int k) const {
  assert(k >= 0 && k < 4);
  // Offset 0 spans [first, first + angle] at 1 deg: angle + 1 beams; offsets 0.25..0.75
  // end before first + angle: angle beams. 4 * angle + 1 = the complete scan.
  return k == 0 ? variant_.angle_deg + 1U : variant_.angle_deg;
}

void InterlaceAssembler::drop_cycle() {
  dropped_partials_ += static_cast<unsigned>(std::popcount(seen_mask_));
  current_.reset();
  seen_mask_ = 0;
}

std::optional<AssembledScan> InterlaceAssembler::add(const ScanReply& scan, double stamp_s) {
  const std::size_t full = variant_.beam_count();
  if (variant_.resolution_cdeg != 25 || (scan.partial_bits == 0 && scan.values.size() == full)) {
    if (scan.values.size() != full) {
      ++dropped_partials_;  // a scan of another variant: never reinterpret it
      return std::nullopt;
    }
    ++assembled_;
    return AssembledScan{scan.values, scan.units, scan.status, stamp_s, stamp_s};
  }
  const int k = scan.partial_index();
  if (scan.values.size() != partial_count(k)) {
    ++dropped_partials_;
    return std::nullopt;
  }
  if (k == 0) {
    drop_cycle();  // a new revolution cycle: leftovers of an unfinished one are lost
    current_ =
        AssembledScan{std::vector<Measurement>(full), scan.units, scan.status, stamp_s, stamp_s};
  } else if (!current_ || (seen_mask_ & (1U << k)) != 0 || current_->units != scan.units) {
    // No cycle open (its partial 0 was lost), a repeat, or a units change: unusable.
    drop_cycle();
    ++dropped_partials_;
    return std::nullopt;
  }
  for (std::size_t i = 0; i < scan.values.size(); ++i) {
    current_->values[4 * i + static_cast<std::size_t>(k)] = scan.values[i];
  }
  seen_mask_ |= 1U << k;
  current_->status = scan.status;
  current_->last_stamp_s = stamp_s;
  if (seen_mask_ != 0xFU) return std::nullopt;
  AssembledScan done = std::move(*current_);
  current_.reset();
  seen_mask_ = 0;
  ++assembled_;
  return done;
}

}  // namespace patrol::sick
