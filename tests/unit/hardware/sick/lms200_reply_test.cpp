#include "hardware/sick/lms200_reply.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace patrol::sick {
namespace {

using Bytes = std::vector<std::uint8_t>;

Telegram from_scanner(Bytes payload) { return Telegram{kScannerAddress, std::move(payload)}; }

// By value: the replies parsed in these tests are temporaries.
template <class T>
T as(const Reply& reply) {
  if (const auto* m = std::get_if<MalformedReply>(&reply)) {
    ADD_FAILURE() << m->message;
  }
  EXPECT_TRUE(std::holds_alternative<T>(reply)) << "variant index " << reply.index();
  return std::holds_alternative<T>(reply) ? std::get<T>(reply) : T{};
}

TEST(Lms200Reply, ModeSwitchVector) {
  // 02 80 03 00 A0 00 10 16 0A, decoded by the decoder then parsed.
  TelegramDecoder decoder;
  const auto events = decoder.feed(Bytes{0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A});
  ASSERT_EQ(events.size(), 1U);
  const auto& r = as<ModeSwitchReply>(parse_reply(events[0].telegram));
  EXPECT_TRUE(r.accepted());
  EXPECT_EQ(r.status.raw, 0x10);
  EXPECT_TRUE(r.status.healthy());
  EXPECT_EQ(encode(reply_telegram(r)),
            (Bytes{0x02, 0x80, 0x03, 0x00, 0xA0, 0x00, 0x10, 0x16, 0x0A}));
  EXPECT_FALSE(as<ModeSwitchReply>(parse_reply(from_scanner({0xA0, 0x01, 0x10}))).accepted());
}

TEST(Lms200Reply, ScanDataWordsCountPartialAndUnits) {
  // Count 3, partial index 2 (bit 12), bit 13 set, units mm (bit 14): 0x7003.
  const Bytes p{0xB0, 0x03, 0x70, 0xE8, 0x03,  // 1000 mm, no flags
                0xFF, 0x3F,                    // 8191 with flag bit 13: invalid
                0x34, 0x92,                    // 0x1234 = 4660 mm, flags 0b100
                0x10};
  const auto& scan = as<ScanReply>(parse_reply(from_scanner(p)));
  ASSERT_EQ(scan.values.size(), 3U);
  EXPECT_EQ(scan.partial_bits, 0b110);
  EXPECT_EQ(scan.partial_index(), 2);
  EXPECT_EQ(scan.units, Units::kMillimetres);
  EXPECT_EQ(scan.values[0].value, 1000);
  EXPECT_EQ(scan.values[0].range_mm(scan.units), 1000U);
  EXPECT_EQ(scan.values[1].no_return, NoReturn::kInvalid);
  EXPECT_EQ(scan.values[1].flags, 1);
  EXPECT_FALSE(scan.values[1].range_mm(scan.units).has_value());
  EXPECT_EQ(scan.values[2].value, 0x1234);
  EXPECT_EQ(scan.values[2].flags, 4);
  EXPECT_TRUE(scan.trailer.empty());
  EXPECT_EQ(scan.status.raw, 0x10);
  EXPECT_EQ(reply_telegram(scan).payload, p);  // re-encoding is byte-exact
}

TEST(Lms200Reply, ScanCountUsesTenBitsAndCentimetresScale) {
  // Count 0x3FF would need 2046 value bytes: more than the telegram holds, so malformed;
  // count 361 (0x169) in cm (units 00) is a normal 180 deg / 0.5 deg scan.
  Bytes p{0xB0, 0x69, 0x01};
  for (int i = 0; i < 361; ++i) {
    p.push_back(0x64);  // 100 cm
    p.push_back(0x00);
  }
  p.push_back(0x10);
  const auto& scan = as<ScanReply>(parse_reply(from_scanner(p)));
  ASSERT_EQ(scan.values.size(), 361U);
  EXPECT_EQ(scan.units, Units::kCentimetres);
  EXPECT_EQ(scan.values[360].range_mm(scan.units), 1000U);
  EXPECT_EQ(scan.partial_bits, 0);
}

TEST(Lms200Reply, ScanWithRealTimeIndexKeepsTheTrailer) {
  const Bytes p{0xB0, 0x01, 0x40, 0x0A, 0x00, 0x2C, 0x10};
  const auto& scan = as<ScanReply>(parse_reply(from_scanner(p)));
  EXPECT_EQ(scan.trailer, (Bytes{0x2C}));
  EXPECT_EQ(scan.values[0].value, 10);
}

TEST(Lms200Reply, ScanWhoseCountDisagreesWithItsLengthIsMalformed) {
  // Count 5 but only 2 values present.
  const auto short_scan = parse_reply(from_scanner({0xB0, 0x05, 0x40, 1, 0, 2, 0, 0x10}));
  ASSERT_TRUE(std::holds_alternative<MalformedReply>(short_scan));
  EXPECT_NE(std::get<MalformedReply>(short_scan).message.find("count 5"), std::string::npos);
  // Count 1 with 6 unexplained bytes.
  const auto long_scan =
      parse_reply(from_scanner({0xB0, 0x01, 0x40, 1, 0, 9, 9, 9, 9, 9, 9, 0x10}));
  EXPECT_TRUE(std::holds_alternative<MalformedReply>(long_scan));
  // Units 11 reserved.
  EXPECT_TRUE(std::holds_alternative<MalformedReply>(
      parse_reply(from_scanner({0xB0, 0x01, 0xC0, 1, 0, 0x10}))));
  EXPECT_TRUE(std::holds_alternative<MalformedReply>(parse_reply(from_scanner({0xB0, 0x01}))));
}

TEST(Lms200Reply, EverySpecialDistanceCodeIsANoReturnWithItsReason) {
  struct Case {
    std::uint16_t code;
    NoReturn reason;
  };
  const Case cases[] = {{8191, NoReturn::kInvalid},      {8190, NoReturn::kDazzled},
                        {8189, NoReturn::kOverflow},     {8187, NoReturn::kLowSignal},
                        {8186, NoReturn::kReadError},    {8183, NoReturn::kBeyondRange},
                        {8184, NoReturn::kReservedCode}, {8185, NoReturn::kReservedCode},
                        {8188, NoReturn::kReservedCode}};
  for (const Case& c : cases) {
    // Through a whole scan telegram, with field flags set, so the mask is exercised too.
    const auto word = static_cast<std::uint16_t>(c.code | 0xE000);
    const Bytes p{0xB0,
                  0x01,
                  0x40,
                  static_cast<std::uint8_t>(word & 0xFF),
                  static_cast<std::uint8_t>(word >> 8),
                  0x10};
    const auto& scan = as<ScanReply>(parse_reply(from_scanner(p)));
    EXPECT_EQ(scan.values[0].no_return, c.reason) << c.code;
    EXPECT_FALSE(scan.values[0].has_return()) << c.code;
    EXPECT_FALSE(scan.values[0].range_mm(Units::kMillimetres).has_value()) << c.code;
    EXPECT_NE(to_string(c.reason), "return");
    if (c.reason != NoReturn::kReservedCode) {
      EXPECT_EQ(special_code(c.reason), c.code);
    }
  }
  EXPECT_EQ(classify_distance(8182), NoReturn::kNone);
  EXPECT_EQ(classify_distance(0), NoReturn::kNone);
}

TEST(Lms200Reply, RangesBeyondThirteenBitsBecomeBeyondRange) {
  EXPECT_EQ(measurement_from_mm(8182.4, Units::kMillimetres).value, 8182);
  EXPECT_EQ(measurement_from_mm(8182.6, Units::kMillimetres).no_return, NoReturn::kBeyondRange);
  EXPECT_EQ(measurement_from_mm(20000.0, Units::kCentimetres).value, 2000);
  EXPECT_EQ(
      measurement_from_mm(std::numeric_limits<double>::infinity(), Units::kMillimetres).no_return,
      NoReturn::kBeyondRange);
  EXPECT_EQ(measurement_from_mm(std::nan(""), Units::kMillimetres).no_return,
            NoReturn::kBeyondRange);
}

TEST(Lms200Reply, Variant) {
  const auto& r = as<VariantReply>(parse_reply(from_scanner({0xBB, 0x01, 100, 0, 25, 0, 0x10})));
  EXPECT_TRUE(r.accepted);
  EXPECT_EQ(r.variant, (Variant{100, 25}));
  EXPECT_FALSE(
      as<VariantReply>(parse_reply(from_scanner({0xBB, 0x00, 180, 0, 50, 0, 0x10}))).accepted);
  EXPECT_TRUE(std::holds_alternative<MalformedReply>(
      parse_reply(from_scanner({0xBB, 0x01, 100, 0, 0x10}))));
}

TEST(Lms200Reply, ConfigReadAndWriteAcceptBlocksOf32BytesOrMore) {
  for (const std::size_t n : {32U, 33U, 35U}) {
    Bytes p{0xF4};
    for (std::size_t i = 0; i < n; ++i) p.push_back(static_cast<std::uint8_t>(i));
    p.push_back(0x10);
    const auto& r = as<ConfigReply>(parse_reply(from_scanner(p)));
    EXPECT_EQ(r.config.bytes.size(), n);
    EXPECT_EQ(r.config.measuring_mode(), 4);
    EXPECT_EQ(r.config.bytes[5], 5);

    Bytes w{0xF7, 0x01};
    w.insert(w.end(), p.begin() + 1, p.end());
    const auto& wr = as<ConfigWriteReply>(parse_reply(from_scanner(w)));
    EXPECT_TRUE(wr.accepted);
    EXPECT_EQ(wr.config, r.config);
    EXPECT_EQ(reply_telegram(wr).payload, w);
  }
  Bytes too_short{0xF4};
  too_short.resize(1 + 31, 0);
  too_short.push_back(0x10);
  EXPECT_TRUE(std::holds_alternative<MalformedReply>(parse_reply(from_scanner(too_short))));
  ConfigBlock units{Bytes(32, 0)};
  EXPECT_EQ(units.units(), Units::kCentimetres);
}

TEST(Lms200Reply, TypeStatusResetPowerOnIncorrect) {
  const std::string type = "LMS200;30106;V02.10 ";
  Bytes t{0xBA};
  t.insert(t.end(), type.begin(), type.end());
  t.push_back(0x10);
  EXPECT_EQ(as<TypeReply>(parse_reply(from_scanner(t))).type, type);

  Bytes s{0xB1, 'V', '0', '2', '.', '1', '0', ' ', 0x25, 0x00, 0x00};
  s.push_back(0x10);
  const auto& st = as<StatusReply>(parse_reply(from_scanner(s)));
  EXPECT_EQ(st.software_version(), "V02.10 ");
  EXPECT_EQ(st.operating_mode(), 0x25);

  EXPECT_EQ(as<ResetReply>(parse_reply(from_scanner({0x91, 0x10}))).status.raw, 0x10);

  Bytes on{0x90};
  on.insert(on.end(), type.begin(), type.end());
  on.push_back(0x10);
  EXPECT_EQ(as<PowerOnReply>(parse_reply(from_scanner(on))).text, type);

  const auto& bad = as<IncorrectCommandReply>(parse_reply(from_scanner({0x92, 0x10})));
  EXPECT_TRUE(bad.data.empty());
  EXPECT_EQ(bad.status.raw, 0x10);

  const auto& unknown = as<UnknownReply>(parse_reply(from_scanner({0xB7, 1, 2, 0x10})));
  EXPECT_EQ(unknown.command, 0xB7);
  EXPECT_EQ(unknown.data, (Bytes{1, 2, 0x10}));
}

TEST(Lms200Reply, StatusByteFlags) {
  EXPECT_TRUE((DeviceStatus{0x10}).healthy());
  EXPECT_EQ((DeviceStatus{0x13}).error_class(), 3);
  EXPECT_FALSE((DeviceStatus{0x13}).healthy());
  EXPECT_TRUE((DeviceStatus{0x90}).polluted());
}

TEST(Lms200Reply, EveryTypeRoundTripsThroughItsTelegram) {
  ScanReply scan;
  scan.units = Units::kCentimetres;
  scan.partial_bits = 3;
  scan.values = {measurement_from_mm(1234.0, Units::kCentimetres), decode_measurement(8190),
                 decode_measurement(0x2005)};
  const Reply replies[] = {
      ModeSwitchReply{2, {0x10}},
      scan,
      VariantReply{true, {100, 50}, {0x10}},
      ConfigReply{ConfigBlock{Bytes(33, 7)}, {0x11}},
      ConfigWriteReply{false, ConfigBlock{Bytes(32, 1)}, {0x10}},
      TypeReply{"LMS200;30106;V02.10 ", {0x10}},
      StatusReply{Bytes(150, 3), {0x10}},
      ResetReply{{0x10}},
      PowerOnReply{"LMS200;30106;V02.10 ", {0x10}},
      IncorrectCommandReply{{}, {0x10}},
  };
  for (const Reply& r : replies) {
    TelegramDecoder decoder;
    const auto events = decoder.feed(encode(reply_telegram(r)));
    ASSERT_EQ(events.size(), 1U);
    EXPECT_EQ(parse_reply(events[0].telegram), r) << "variant index " << r.index();
  }
}

}  // namespace
}  // namespace patrol::sick
