// PowerCube M5-over-RS-232 framing (hardware/powercube). The expected bytes are worked
// out by hand from the framing the vendor's host library documents (docs/protocols.md):
// no capture from a real module was available, so these check the implementation of
// the published rules, not a device.

#include "hardware/powercube/powercube_protocol.hpp"

#include <gtest/gtest.h>

#include <vector>

namespace patrol::powercube {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::vector<DecodedFrame> decode(const Bytes& bytes, FrameDecoder& d) {
  std::vector<DecodedFrame> out;
  d.feed(bytes, out);
  return out;
}

TEST(PowerCubeFrame, GetPositionOfModule11) {
  // Header 0 = (11 >> 3) | 0x04 = 0x05; header 1 = (11 << 5 & 0xFF) | 2 = 0x62;
  // BCC = 0x05 + 0x62 + 0x0A + 0x3C = 0xAD (no carry).
  EXPECT_EQ(encode(get_parameter(11, kParamPosition)),
            (Bytes{0x02, 0x05, 0x62, 0x0A, 0x3C, 0xAD, 0x03}));
}

TEST(PowerCubeFrame, SpecialBytesAreEscapedIncludingTheChecksum) {
  // Halt of module 12: data 0x02 is STX, sent as 10 82; BCC 0x05 + 0x81 + 0x02 = 0x88.
  EXPECT_EQ(encode(halt(12)), (Bytes{0x02, 0x05, 0x81, 0x10, 0x82, 0x88, 0x03}));
  // Reset of module 8: header 1 = (8 << 5 & 0xFF) | 1 = 0x01, data 0x00,
  // BCC = 0x05 + 0x01 + 0x00 = 0x06; header 0 = 1 | 4.
  EXPECT_EQ(encode(reset(8)), (Bytes{0x02, 0x05, 0x01, 0x00, 0x06, 0x03}));
  // Module 0, get parameter 0x10: header 1 = 0x02 (STX) and the parameter 0x10 (DLE)
  // are escaped; BCC = 0x04 + 0x02 + 0x0A + 0x10 = 0x20.
  EXPECT_EQ(encode(get_parameter(0, 0x10)),
            (Bytes{0x02, 0x04, 0x10, 0x82, 0x0A, 0x10, 0x90, 0x20, 0x03}));
}

TEST(PowerCubeFrame, ChecksumFoldsTheCarry) {
  // Max velocity 1.0f (00 00 80 3F) for module 11: sum = 0x05 + 0x66 + 0x08 + 0x48 +
  // 0x00 + 0x00 + 0x80 + 0x3F = 0x17A; BCC = 0x7A + 0x01 = 0x7B.
  const Message m = set_parameter(11, kParamMaxVelocity, 1.0F);
  EXPECT_EQ(m.data, (Bytes{0x08, 0x48, 0x00, 0x00, 0x80, 0x3F}));
  EXPECT_EQ(checksum(Bytes{0x05, 0x66, 0x08, 0x48, 0x00, 0x00, 0x80, 0x3F}), 0x7B);
  EXPECT_EQ(encode(m), (Bytes{0x02, 0x05, 0x66, 0x08, 0x48, 0x00, 0x00, 0x80, 0x3F, 0x7B, 0x03}));
}

TEST(PowerCubeFrame, RefusesWhatNoFrameCanCarry) {
  EXPECT_THROW(encode({32, Direction::kToModule, {0x00}}), std::invalid_argument);
  EXPECT_THROW(encode({-1, Direction::kToModule, {0x00}}), std::invalid_argument);
  EXPECT_THROW(encode({1, Direction::kToModule, {}}), std::invalid_argument);
  EXPECT_THROW(encode({1, Direction::kToModule, Bytes(9, 0)}), std::invalid_argument);
}

TEST(PowerCubeDecoder, RoundTripsEveryModuleAndAwkwardPayloads) {
  FrameDecoder d;
  for (int id = 0; id <= kMaxModuleId; ++id) {
    for (const Bytes& data :
         {Bytes{0x0A, 0x3C}, Bytes{0x02, 0x03, 0x10, 0x02, 0x03, 0x10, 0x02, 0x03}, Bytes{0x10}}) {
      const Message m{id, Direction::kFromModule, data};
      const auto frames = decode(encode(m), d);
      ASSERT_EQ(frames.size(), 1U);
      EXPECT_EQ(frames[0].message, m);
      EXPECT_TRUE(frames[0].checksum_ok);
    }
  }
  EXPECT_EQ(d.counters().bad_frames, 0U);
  // The longest frame: every byte escaped stays within kMaxFrameBytes.
  EXPECT_LE(encode({0, Direction::kToModule, Bytes(8, 0x10)}).size(), kMaxFrameBytes);
}

TEST(PowerCubeDecoder, ByteByByteAfterGarbage) {
  FrameDecoder d;
  const Bytes frame = encode({11, Direction::kFromModule, {0x0A, 0x3C, 0, 0, 0x80, 0x3F}});
  Bytes stream{0xFF, 0x10, 0x83};  // noise, even a stray escape
  stream.insert(stream.end(), frame.begin(), frame.end());
  std::vector<DecodedFrame> out;
  for (const std::uint8_t b : stream) d.feed(Bytes{b}, out);
  ASSERT_EQ(out.size(), 1U);
  EXPECT_EQ(float_reply(out[0].message, 11, kParamPosition), 1.0F);
  EXPECT_EQ(d.counters().garbage_bytes, 3U);
}

TEST(PowerCubeDecoder, WrongChecksumIsFlaggedAndCounted) {
  FrameDecoder d;
  Bytes frame = encode(get_parameter(11, kParamPosition));
  frame[5] ^= 0x01;  // BCC
  const auto frames = decode(frame, d);
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_FALSE(frames[0].checksum_ok);
  EXPECT_EQ(d.counters().bad_checksum, 1U);
}

TEST(PowerCubeDecoder, CutFrameRestartsAtTheNextStx) {
  FrameDecoder d;
  Bytes a = encode(get_parameter(11, kParamPosition));
  const Bytes b = encode(get_parameter(12, kParamState));
  a.resize(4);  // lost its tail
  a.insert(a.end(), b.begin(), b.end());
  const auto frames = decode(a, d);
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].message.module_id, 12);
  EXPECT_EQ(d.counters().bad_frames, 1U);
}

TEST(PowerCubeDecoder, LengthMustAgreeWithTheHeaderAndEscapesMustBeKnown) {
  FrameDecoder d;
  // Header says 3 data bytes, 2 follow.
  EXPECT_TRUE(decode(Bytes{0x02, 0x09, 0x63, 0x0A, 0x3C, 0x00, 0x03}, d).empty());
  // DLE followed by a byte that is no escape.
  EXPECT_TRUE(decode(Bytes{0x02, 0x09, 0x62, 0x10, 0x41, 0x3C, 0x00, 0x03}, d).empty());
  // Too short to hold header, data and BCC.
  EXPECT_TRUE(decode(Bytes{0x02, 0x09, 0x61, 0x03}, d).empty());
  EXPECT_EQ(d.counters().bad_frames, 3U);
}

TEST(PowerCubeDecoder, NeverHoldsMoreThanTheLongestFrame) {
  FrameDecoder d;
  Bytes flood{0x02};
  flood.insert(flood.end(), 1000, 0x41);  // no ETX ever
  const Bytes good = encode(halt(3));
  flood.insert(flood.end(), good.begin(), good.end());
  const auto frames = decode(flood, d);
  ASSERT_EQ(frames.size(), 1U);
  EXPECT_EQ(frames[0].message.data, Bytes{kCmdHalt});
  EXPECT_EQ(d.counters().overlong, 1U);
}

TEST(PowerCubeReply, MatchesModuleCommandAndParameter) {
  const Message pos{11, Direction::kFromModule, {0x0A, 0x3C, 0xDB, 0x0F, 0x49, 0x40}};  // pi
  EXPECT_NEAR(*float_reply(pos, 11, kParamPosition), 3.14159265F, 1e-6F);
  EXPECT_FALSE(float_reply(pos, 12, kParamPosition).has_value());  // another module's
  EXPECT_FALSE(float_reply(pos, 11, kParamVelocity).has_value());  // another parameter
  Message echo = pos;
  echo.direction = Direction::kToModule;  // our own request echoed back is no reply
  EXPECT_FALSE(float_reply(echo, 11, kParamPosition).has_value());
  const Message state{11, Direction::kFromModule, {0x0A, 0x27, 0x02, 0x00, 0x00, 0x80}};
  EXPECT_EQ(u32_reply(state, 11, kParamState), 0x80000002U);
  EXPECT_TRUE(is_reply_to({11, Direction::kFromModule, {0x02}}, 11, kCmdHalt));
  EXPECT_FALSE(is_reply_to({11, Direction::kFromModule, {0x0B, 0x04}}, 11, kCmdSetMotion, 0x07));
  EXPECT_EQ(move_ramp(12, 0.5F).data, (Bytes{0x0B, 0x04, 0x00, 0x00, 0x00, 0x3F}));
}

}  // namespace
}  // namespace patrol::powercube
