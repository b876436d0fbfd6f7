// libFuzzer target: the PTU reply parser on arbitrary bytes, in chunks chosen by the
// first byte. Invariants: the line buffer stays bounded, number()/integer() never
// misbehave, and the degree/step conversion rejects what it cannot take with its typed
// error only.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "hardware/ptu/ptu_protocol.hpp"

using namespace patrol::ptu;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 32;
  const std::string_view input(reinterpret_cast<const char*>(data + 1), size - 1);
  PtuReplyParser parser;
  std::vector<PtuReply> replies;
  const AxisCalibration pan{185.1428, -3090, 3090};
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    parser.feed(input.substr(at, chunk), replies);
    if (parser.buffered() > PtuReplyParser::kMaxLineLength) std::abort();
  }
  for (const PtuReply& r : replies) {
    if (r.kind == PtuReply::Kind::kLimitHit && !r.axis) std::abort();
    if (const auto v = r.number()) {
      try {
        (void)format_position_deg(Axis::kPan, *v, pan);
        (void)format_speed_deg(Axis::kPan, *v, pan);
      } catch (const PtuRangeError&) {
      }
    }
    (void)r.integer();
  }
  return 0;
}
