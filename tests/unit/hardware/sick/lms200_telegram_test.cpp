#include "hardware/sick/lms200_telegram.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace patrol::sick {
namespace {

using Bytes = std::vector<std::uint8_t>;

// The known vectors of the issue (taken from the LMS 2xx telegram listing's examples).
TEST(Lms200Telegram, ReproducesTheKnownCommandVectors) {
  EXPECT_EQ(encode_switch_baud(BaudRate::k38400),
            (Bytes{0x02, 0x00, 0x02, 0x00, 0x20, 0x40, 0x50, 0x08}));
  EXPECT_EQ(encode_continuous_output(), (Bytes{0x02, 0x00, 0x02, 0x00, 0x20, 0x24, 0x34, 0x08}));
  EXPECT_EQ(encode_setup_mode("SICK_LMS"), (Bytes{0x02, 0x00, 0x0A, 0x00, 0x20, 0x00, 0x53, 0x49,
                                                  0x43, 0x4B, 0x5F, 0x4C, 0x4D, 0x53, 0xBE, 0xC5}));
}

TEST(Lms200Telegram, CrcOfTheModeSwitchReplyVector) {
  const Bytes reply{0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10};
  EXPECT_EQ(crc16(reply), 0x0A16);  // sent 16 0A: low byte first
  EXPECT_EQ(encode(kScannerAddress, Bytes{0xA0, 0x00, 0x10}),
            (Bytes{0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A}));
}

TEST(Lms200Telegram, CrcDependsOnOrderAndOnEveryByte) {
  // The algorithm xors byte pairs: swapping two bytes or flipping one bit must change it.
  const Bytes a{0x02, 0x00, 0x02, 0x00, 0x20, 0x40};
  Bytes swapped = a;
  std::swap(swapped[4], swapped[5]);
  EXPECT_NE(crc16(a), crc16(swapped));
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      Bytes flipped = a;
      flipped[i] = static_cast<std::uint8_t>(flipped[i] ^ (1U << bit));
      EXPECT_NE(crc16(a), crc16(flipped)) << "byte " << i << " bit " << bit;
    }
  }
  EXPECT_EQ(crc16(Bytes{}), 0);
}

// Payload of a complete host telegram, checking header and CRC on the way.
Bytes payload_of(const Bytes& telegram) {
  EXPECT_GE(telegram.size(), kHeaderLength + kCrcLength + 1);
  EXPECT_EQ(telegram[0], kStx);
  EXPECT_EQ(telegram[1], kHostAddress);
  const std::size_t length = telegram[2] | (telegram[3] << 8U);
  EXPECT_EQ(telegram.size(), kHeaderLength + length + kCrcLength);
  const std::uint16_t crc = crc16(std::span(telegram).first(telegram.size() - 2));
  EXPECT_EQ(telegram[telegram.size() - 2], crc & 0xFF);
  EXPECT_EQ(telegram[telegram.size() - 1], crc >> 8);
  return Bytes(telegram.begin() + 4, telegram.end() - 2);
}

TEST(Lms200Telegram, EveryCommandHasItsPayload) {
  EXPECT_EQ(payload_of(encode_switch_baud(BaudRate::k9600)), (Bytes{0x20, 0x42}));
  EXPECT_EQ(payload_of(encode_switch_baud(BaudRate::k19200)), (Bytes{0x20, 0x41}));
  EXPECT_EQ(payload_of(encode_switch_baud(BaudRate::k38400)), (Bytes{0x20, 0x40}));
  EXPECT_EQ(payload_of(encode_switch_baud(BaudRate::k500000)), (Bytes{0x20, 0x48}));
  EXPECT_EQ(payload_of(encode_stop_continuous()), (Bytes{0x20, 0x25}));
  EXPECT_EQ(payload_of(encode_operating_mode(OperatingMode::kContinuousPartial)),
            (Bytes{0x20, 0x2A}));
  EXPECT_EQ(payload_of(encode_set_variant({100, 25})), (Bytes{0x3B, 100, 0, 25, 0}));
  EXPECT_EQ(payload_of(encode_set_variant({180, 50})), (Bytes{0x3B, 180, 0, 50, 0}));
  EXPECT_EQ(payload_of(encode_read_config()), (Bytes{0x74}));
  EXPECT_EQ(payload_of(encode_request_type()), (Bytes{0x3A}));
  EXPECT_EQ(payload_of(encode_request_status()), (Bytes{0x31}));
  EXPECT_EQ(payload_of(encode_reset()), (Bytes{0x10}));
  EXPECT_EQ(payload_of(encode_single_scan()), (Bytes{0x30, 0x01}));
  ConfigBlock config{Bytes(34, 0)};
  config.set_units(Units::kMillimetres);
  Bytes expected{0x77};
  expected.insert(expected.end(), config.bytes.begin(), config.bytes.end());
  EXPECT_EQ(payload_of(encode_write_config(config)), expected);
  EXPECT_EQ(config.bytes[5], 0x01);
}

TEST(Lms200Telegram, RejectsWhatTheDeviceCannotTake) {
  EXPECT_THROW(encode_set_variant({180, 25}), std::invalid_argument);  // no 180 at 0.25
  EXPECT_THROW(encode_set_variant({90, 100}), std::invalid_argument);
  EXPECT_THROW(encode_write_config(ConfigBlock{Bytes(31, 0)}), std::invalid_argument);
  EXPECT_THROW(encode_setup_mode("short"), std::invalid_argument);
  EXPECT_NO_THROW(encode_write_config(ConfigBlock{Bytes(32, 0)}));
}

TEST(Lms200Telegram, VariantGeometry) {
  EXPECT_EQ((Variant{100, 25}).beam_count(), 401U);
  EXPECT_EQ((Variant{100, 50}).beam_count(), 201U);
  EXPECT_EQ((Variant{100, 100}).beam_count(), 101U);
  EXPECT_EQ((Variant{180, 50}).beam_count(), 361U);
  EXPECT_EQ((Variant{180, 100}).beam_count(), 181U);
  EXPECT_DOUBLE_EQ((Variant{100, 25}).first_beam_deg(), 40.0);
  EXPECT_DOUBLE_EQ((Variant{180, 50}).first_beam_deg(), 0.0);
}

const Bytes kModeReply{0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A};

TEST(Lms200Decoder, DecodesAckThenReplyFedByteByByte) {
  TelegramDecoder decoder;
  std::vector<DecoderEvent> events;
  decoder.feed(Bytes{kAck}, events);
  for (const std::uint8_t b : kModeReply) decoder.feed(Bytes{b}, events);
  ASSERT_EQ(events.size(), 2U);
  EXPECT_EQ(events[0].kind, DecoderEvent::Kind::kAckByte);
  EXPECT_EQ(events[1].kind, DecoderEvent::Kind::kTelegram);
  EXPECT_EQ(events[1].telegram.address, kScannerAddress);
  EXPECT_EQ(events[1].telegram.payload, (Bytes{0xA0, 0x00, 0x10}));
  EXPECT_EQ(decoder.counters().telegrams, 1U);
  EXPECT_EQ(decoder.counters().acks, 1U);
  EXPECT_EQ(decoder.buffered(), 0U);
}

TEST(Lms200Decoder, NakIsAnEvent) {
  TelegramDecoder decoder;
  const auto events = decoder.feed(Bytes{kNak});
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].kind, DecoderEvent::Kind::kNakByte);
  EXPECT_EQ(decoder.counters().naks, 1U);
}

TEST(Lms200Decoder, ScannerSideTreatsAckBytesAsGarbage) {
  TelegramDecoder decoder(DecoderOptions{.accept_ack_nak = false});
  Bytes in{kAck, kNak};
  const Bytes cmd = encode_request_type();
  in.insert(in.end(), cmd.begin(), cmd.end());
  const auto events = decoder.feed(in);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].telegram.payload, (Bytes{0x3A}));
  EXPECT_EQ(decoder.counters().garbage_bytes, 2U);
}

TEST(Lms200Decoder, SkipsGarbageBeforeStxAndCountsIt) {
  TelegramDecoder decoder;
  Bytes in{0xFF, 0x00, 0x33, 0x80};
  in.insert(in.end(), kModeReply.begin(), kModeReply.end());
  const auto events = decoder.feed(in);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].telegram.payload, (Bytes{0xA0, 0x00, 0x10}));
  EXPECT_EQ(decoder.counters().garbage_bytes, 4U);
}

TEST(Lms200Decoder, BadCrcIsCountedAndTheNextTelegramStillDecodes) {
  TelegramDecoder decoder;
  Bytes corrupted = kModeReply;
  corrupted[5] = 0x01;  // result byte hit by noise
  Bytes in = corrupted;
  in.insert(in.end(), kModeReply.begin(), kModeReply.end());
  const auto events = decoder.feed(in);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].telegram.payload, (Bytes{0xA0, 0x00, 0x10}));
  EXPECT_EQ(decoder.counters().bad_crc, 1U);
  EXPECT_EQ(decoder.counters().resyncs, 1U);
  EXPECT_EQ(decoder.counters().telegrams, 1U);
}

TEST(Lms200Decoder, FindsATelegramThatStartsInsideAFalseFrame) {
  // A stray STX whose "length" swallows the start of a real telegram: the decoder must
  // re-scan the swallowed bytes after the CRC fails, not throw them away.
  TelegramDecoder decoder;
  Bytes in{0x02, 0x80, 0x04, 0x00};  // claims 4 payload bytes + 2 CRC bytes
  in.insert(in.end(), kModeReply.begin(), kModeReply.end());
  const auto events = decoder.feed(in);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].telegram.payload, (Bytes{0xA0, 0x00, 0x10}));
  EXPECT_EQ(decoder.counters().bad_crc, 1U);
}

TEST(Lms200Decoder, TruncatedTelegramFollowedByAGoodOne) {
  // A dropped byte in the first telegram: its CRC check spans into the second one.
  TelegramDecoder decoder;
  Bytes in(kModeReply.begin(), kModeReply.end());
  in.erase(in.begin() + 6);
  in.insert(in.end(), kModeReply.begin(), kModeReply.end());
  const auto events = decoder.feed(in);
  ASSERT_EQ(events.size(), 1U);
  EXPECT_EQ(events[0].telegram.payload, (Bytes{0xA0, 0x00, 0x10}));
  EXPECT_GE(decoder.counters().resyncs, 1U);
}

TEST(Lms200Decoder, RejectsOversizeLengthBeforeBufferingAnyPayload) {
  TelegramDecoder decoder;
  // The header alone: the decision must come now, not after 65535 bytes.
  EXPECT_TRUE(decoder.feed(Bytes{0x02, 0x80, 0xFF, 0xFF}).empty());
  EXPECT_EQ(decoder.counters().bad_length, 1U);
  EXPECT_EQ(decoder.buffered(), 0U);
  // Just above the limit is rejected too; the limit itself is a legal length.
  const auto over = static_cast<std::uint8_t>((kMaxPayloadLength + 1) & 0xFF);
  const auto over_hi = static_cast<std::uint8_t>((kMaxPayloadLength + 1) >> 8);
  decoder.feed(Bytes{0x02, 0x80, over, over_hi});
  EXPECT_EQ(decoder.counters().bad_length, 2U);
  EXPECT_EQ(decoder.buffered(), 0U);
  const auto at = static_cast<std::uint8_t>(kMaxPayloadLength & 0xFF);
  const auto at_hi = static_cast<std::uint8_t>(kMaxPayloadLength >> 8);
  decoder.feed(Bytes{0x02, 0x80, at, at_hi});
  EXPECT_EQ(decoder.counters().bad_length, 2U);
  EXPECT_EQ(decoder.buffered(), kHeaderLength);
  decoder.reset();
  // A zero length is no telegram either, and a good telegram right after still decodes.
  Bytes in{0x02, 0x80, 0x00, 0x00};
  in.insert(in.end(), kModeReply.begin(), kModeReply.end());
  const auto events = decoder.feed(in);
  EXPECT_EQ(decoder.counters().bad_length, 3U);
  ASSERT_EQ(events.size(), 1U);
}

TEST(Lms200Decoder, NeverBuffersMoreThanTheLargestTelegram) {
  // Long runs of 0x02: every byte is a candidate STX; the buffer stays bounded.
  TelegramDecoder decoder;
  const Bytes stx_run(5000, 0x02);
  decoder.feed(stx_run);
  EXPECT_LE(decoder.buffered(), kHeaderLength + kMaxPayloadLength + kCrcLength);
  EXPECT_EQ(decoder.counters().telegrams, 0U);
}

}  // namespace
}  // namespace patrol::sick
