#include "core/scan/raw_scan.hpp"

#include <algorithm>

namespace patrol {

bool LaserLine::valid() const {
  if (no_return.size() != range_mm.size()) return false;
  if (!object_id.empty() && object_id.size() != range_mm.size()) return false;
  if (!(step_deg > 0.0)) return false;
  for (std::size_t i = 0; i < range_mm.size(); ++i) {
    if (static_cast<std::uint8_t>(no_return[i]) > kNoReturnLast) return false;
    if ((no_return[i] == NoReturn::kNone) != (range_mm[i] != 0)) return false;
  }
  return true;
}

std::optional<PanTiltSample> interpolate_pantilt(std::span<const PanTiltSample> samples, double t_s,
                                                 double extrapolate_s, double max_gap_s) {
  if (samples.empty()) return std::nullopt;
  if (t_s <= samples.front().stamp_s) {
    if (samples.front().stamp_s - t_s > extrapolate_s) return std::nullopt;
    PanTiltSample s = samples.front();
    s.stamp_s = t_s;
    return s;
  }
  if (t_s >= samples.back().stamp_s) {
    if (t_s - samples.back().stamp_s > extrapolate_s) return std::nullopt;
    PanTiltSample s = samples.back();
    s.stamp_s = t_s;
    return s;
  }
  // First sample later than t; the one before it is at or before t.
  auto after = std::upper_bound(samples.begin(), samples.end(), t_s,
                                [](double t, const PanTiltSample& s) { return t < s.stamp_s; });
  const PanTiltSample& b = *after;
  const PanTiltSample& a = *(after - 1);
  const double dt = b.stamp_s - a.stamp_s;
  if (dt > max_gap_s) return std::nullopt;
  const double w = dt > 0.0 ? (t_s - a.stamp_s) / dt : 0.0;
  return PanTiltSample{t_s, a.pan_deg + w * (b.pan_deg - a.pan_deg),
                       a.tilt_deg + w * (b.tilt_deg - a.tilt_deg)};
}

}  // namespace patrol
