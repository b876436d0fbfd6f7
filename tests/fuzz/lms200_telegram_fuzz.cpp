// libFuzzer target: the LMS 200 telegram decoder and reply parser on arbitrary bytes.
// The first byte chooses the chunk size, so the decoder sees every way of splitting.
// Checked invariants (a violation aborts): the decoder never holds more than one
// telegram's worth of bytes, and every typed reply re-encodes to a telegram that parses
// back to the same reply.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <variant>

#include "hardware/sick/lms200_interlace.hpp"
#include "hardware/sick/lms200_reply.hpp"
#include "hardware/sick/lms200_telegram.hpp"

using namespace patrol::sick;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  const std::span<const std::uint8_t> input(data + 1, size - 1);
  TelegramDecoder decoder;
  InterlaceAssembler assembler(Variant{100, 25});
  std::vector<DecoderEvent> events;
  for (std::size_t at = 0; at < input.size(); at += chunk) {
    events.clear();
    decoder.feed(input.subspan(at, std::min(chunk, input.size() - at)), events);
    if (decoder.buffered() > kHeaderLength + kMaxPayloadLength + kCrcLength) std::abort();
    for (const DecoderEvent& e : events) {
      if (e.kind != DecoderEvent::Kind::kTelegram) continue;
      if (e.telegram.payload.empty() || e.telegram.payload.size() > kMaxPayloadLength) {
        std::abort();
      }
      const Reply reply = parse_reply(e.telegram);
      if (const auto* scan = std::get_if<ScanReply>(&reply)) {
        (void)assembler.add(*scan, 0.0);
      }
      if (std::holds_alternative<MalformedReply>(reply)) continue;
      const Telegram again = reply_telegram(reply);
      if (!(parse_reply(again) == reply)) std::abort();
    }
  }
  return 0;
}
