// libFuzzer target: the PowerCube frame decoder on arbitrary bytes, in chunks chosen by
// the first byte. Invariants: every decoded message is one a frame can carry (module id
// 0..31, 1..8 data bytes), and re-encoding it gives a frame that decodes to the same
// message with a correct checksum.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "hardware/powercube/powercube_protocol.hpp"

using namespace patrol::powercube;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 32;
  const std::span<const std::uint8_t> input(data + 1, size - 1);
  FrameDecoder decoder;
  std::vector<DecodedFrame> frames;
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    decoder.feed(input.subspan(at, std::min(chunk, input.size() - at)), frames);
  }
  for (const DecodedFrame& f : frames) {
    const Message& m = f.message;
    if (m.module_id < 0 || m.module_id > kMaxModuleId) std::abort();
    if (m.data.empty() || m.data.size() > kMaxData) std::abort();
    const std::vector<std::uint8_t> again = encode(m);
    if (again.size() > kMaxFrameBytes) std::abort();
    FrameDecoder check;
    std::vector<DecodedFrame> back;
    check.feed(again, back);
    if (back.size() != 1 || !(back[0].message == m) || !back[0].checksum_ok) std::abort();
  }
  return 0;
}
