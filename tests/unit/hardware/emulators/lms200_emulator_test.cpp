#include "hardware/emulators/lms200_emulator.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "hardware/sick/lms200_interlace.hpp"
#include "tests/unit/hardware/emulators/pty_client.hpp"

namespace patrol::emulators {
namespace {

using namespace patrol::sick;
using testing::PtyClient;
using namespace std::chrono_literals;

// Ranges that depend on the beam angle only, so any scan can be checked beam by beam:
// 1 m + 1 cm per degree, with no return between 170 and 175 deg.
std::vector<double> ramp(const LmsScanRequest& r) {
  std::vector<double> out(r.count);
  for (std::size_t i = 0; i < r.count; ++i) {
    const double deg = r.first_beam_deg + r.step_deg * static_cast<double>(i);
    out[i] = (deg > 170.0 && deg < 175.0) ? std::nan("") : 1.0 + 0.01 * deg;
  }
  return out;
}

Measurement ramp_at(double deg) {
  return measurement_from_mm(
      ((deg > 170.0 && deg < 175.0) ? std::nan("") : 1.0 + 0.01 * deg) * 1000.0,
      Units::kMillimetres);
}

struct Link {
  explicit Link(Lms200Emulator& emulator, unsigned baud = 9600)
      : client(emulator.device_path(), baud) {}

  /// Sends `bytes` and reads until a telegram or a NAK, or `timeout`.
  std::vector<DecoderEvent> request(const std::vector<std::uint8_t>& bytes,
                                    std::chrono::milliseconds timeout = 1000ms) {
    client.write(bytes);
    return wait(timeout);
  }
  std::vector<DecoderEvent> wait(std::chrono::milliseconds timeout = 1000ms) {
    std::vector<DecoderEvent> events;
    std::vector<std::uint8_t> raw;
    std::size_t fed = 0;
    client.read_until(raw, timeout, [&](const std::vector<std::uint8_t>& all) {
      decoder.feed(std::span(all).subspan(fed), events);
      fed = all.size();
      for (const DecoderEvent& e : events) {
        if (e.kind != DecoderEvent::Kind::kAckByte) return true;
      }
      return false;
    });
    return events;
  }
  /// The first reply telegram among `events`, parsed.
  static std::optional<Reply> reply(const std::vector<DecoderEvent>& events) {
    for (const DecoderEvent& e : events) {
      if (e.kind == DecoderEvent::Kind::kTelegram) return parse_reply(e.telegram);
    }
    return std::nullopt;
  }
  PtyClient client;
  TelegramDecoder decoder;
};

LmsEmulatorOptions ramp_options() {
  LmsEmulatorOptions o;
  o.ranges = ramp;
  return o;
}

TEST(Lms200Emulator, AnswersAtPowerOnRateWithAckThenReply) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const auto events = link.request(encode_request_type());
  ASSERT_GE(events.size(), 2U);
  EXPECT_EQ(events[0].kind, DecoderEvent::Kind::kAckByte);
  const auto r = Link::reply(events);
  ASSERT_TRUE(r && std::holds_alternative<TypeReply>(*r));
  EXPECT_EQ(std::get<TypeReply>(*r).type, "LMS200;30106;V02.10 ");
  EXPECT_EQ(emulator.mode(), OperatingMode::kOnRequest);  // ranges only on request
}

TEST(Lms200Emulator, TakesItsPowerOnVariantAndUnitsFromTheOptions) {
  LmsEmulatorOptions o = ramp_options();
  o.variant = {100, 50};
  o.units = Units::kCentimetres;
  Lms200Emulator emulator(o);
  Link link(emulator);
  const auto r = Link::reply(link.request(encode_single_scan(), 2000ms));
  ASSERT_TRUE(r && std::holds_alternative<ScanReply>(*r));
  EXPECT_EQ(std::get<ScanReply>(*r).values.size(), 201U);
  EXPECT_EQ(std::get<ScanReply>(*r).units, Units::kCentimetres);
  o.variant = {180, 25};
  EXPECT_THROW(Lms200Emulator{o}, std::invalid_argument);
}

TEST(Lms200Emulator, HostAtAnotherBaudRateGetsNothingUseful) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator, 38400);  // the device is at 9600 after power-on
  const auto events = link.request(encode_request_type(), 300ms);
  EXPECT_FALSE(Link::reply(events).has_value());
  EXPECT_GT(emulator.counters().mismatched_bytes, 0U);
}

TEST(Lms200Emulator, SwitchesBaudAfterReplyingAtTheOldRate) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const auto r = Link::reply(link.request(encode_switch_baud(BaudRate::k500000)));
  ASSERT_TRUE(r && std::holds_alternative<ModeSwitchReply>(*r));
  EXPECT_TRUE(std::get<ModeSwitchReply>(*r).accepted());
  link.client.set_baud(500000);
  std::this_thread::sleep_for(20ms);
  const auto t = Link::reply(link.request(encode_request_type()));
  ASSERT_TRUE(t && std::holds_alternative<TypeReply>(*t));
  EXPECT_EQ(emulator.baud(), BaudRate::k500000);
}

TEST(Lms200Emulator, PacesOutputAtTheLineRate) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  ASSERT_TRUE(Link::reply(link.request(encode_set_variant({100, 100}))));
  // Time from the first byte of the answer (the ACK) to the end of the scan telegram,
  // so that a late start of either thread does not count. The shortest of three: a
  // thread stalled on a loaded machine stretches one run, a wrong pace stretches all.
  double shortest = 1e9;
  for (int run = 0; run < 3; ++run) {
    link.client.write(encode_single_scan());
    std::vector<std::uint8_t> raw;
    std::optional<Clock::time_point> first;
    std::size_t fed = 0;
    std::vector<DecoderEvent> events;
    link.client.read_until(raw, 2000ms, [&](const std::vector<std::uint8_t>& all) {
      if (!all.empty() && !first) first = Clock::now();
      link.decoder.feed(std::span(all).subspan(fed), events);
      fed = all.size();
      return Link::reply(events).has_value();
    });
    ASSERT_TRUE(first.has_value());
    const auto r = Link::reply(events);
    ASSERT_TRUE(r && std::holds_alternative<ScanReply>(*r));
    shortest = std::min(shortest, std::chrono::duration<double>(Clock::now() - *first).count());
  }
  // After the ACK: 4 header + 1 command + 2 count + 101 * 2 values + 1 status + 2 CRC
  // = 212 bytes of 10 bits at 9600 Bd = 0.221 s. Chunks may leave up to 1 ms early
  // (lower bound 90 %: 8 bits per byte instead of 10 would fail it); the upper bound
  // (x1.5 + 50 ms = 0.38 s) catches pacing at half the rate (0.44 s) while leaving room
  // for a 2-core machine's scheduling within the shortest run.
  const double line_s = 212 * 10.0 / 9600.0;
  EXPECT_GT(shortest, 0.9 * line_s);
  EXPECT_LT(shortest, 1.5 * line_s + 0.05);
}

TEST(Lms200Emulator, SingleScanCarriesTheCallbacksRanges) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const auto r = Link::reply(link.request(encode_single_scan(), 2000ms));
  ASSERT_TRUE(r && std::holds_alternative<ScanReply>(*r));
  const ScanReply& scan = std::get<ScanReply>(*r);
  ASSERT_EQ(scan.values.size(), 361U);  // power-on variant 180 deg at 0.5 deg
  EXPECT_EQ(scan.units, Units::kMillimetres);
  for (std::size_t i = 0; i < scan.values.size(); ++i) {
    EXPECT_EQ(scan.values[i], ramp_at(0.5 * static_cast<double>(i))) << "beam " << i;
  }
  EXPECT_EQ(scan.values[345].no_return, NoReturn::kBeyondRange);  // 172.5 deg: no return
}

// Switches to `rate` (500 kBd unless given), the variant, and a mode; returns the link
// ready to stream.
void prepare(Link& link, Variant variant, OperatingMode mode, BaudRate rate = BaudRate::k500000) {
  ASSERT_TRUE(Link::reply(link.request(encode_switch_baud(rate))));
  link.client.set_baud(baud_bits_per_second(rate));
  std::this_thread::sleep_for(20ms);
  const auto v = Link::reply(link.request(encode_set_variant(variant)));
  ASSERT_TRUE(v && std::holds_alternative<VariantReply>(*v));
  ASSERT_TRUE(std::get<VariantReply>(*v).accepted);
  const auto m = Link::reply(link.request(encode_operating_mode(mode)));
  ASSERT_TRUE(m && std::holds_alternative<ModeSwitchReply>(*m));
}

// Collects the scans of `duration`; checks every one of them beam by beam.
struct Stream {
  std::size_t scans = 0;
  std::size_t wrong = 0;
};
Stream collect(Link& link, Variant variant, std::chrono::milliseconds duration) {
  Stream s;
  const auto bytes = link.client.read_for(duration);
  for (const DecoderEvent& e : link.decoder.feed(bytes)) {
    if (e.kind != DecoderEvent::Kind::kTelegram) continue;
    const Reply r = parse_reply(e.telegram);
    if (!std::holds_alternative<ScanReply>(r)) continue;
    const ScanReply& scan = std::get<ScanReply>(r);
    ++s.scans;
    bool ok = scan.values.size() == variant.beam_count();
    for (std::size_t i = 0; ok && i < scan.values.size(); ++i) {
      ok = scan.values[i] ==
           ramp_at(variant.first_beam_deg() + variant.step_deg() * static_cast<double>(i));
    }
    if (!ok) ++s.wrong;
  }
  return s;
}

TEST(Lms200Emulator, StreamsAtTheMirrorRateWhenTheLineHasRoom) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const Variant v{100, 100};  // 101 beams: 212 bytes, 4.2 ms at 500 kBd < 13.3 ms
  prepare(link, v, OperatingMode::kContinuousAll);
  const Stream s = collect(link, v, 500ms);
  // 75 Hz for 0.5 s = 37.5 scans, and never more than the mirror makes (40 allows for
  // the window's edges); a loaded 2-core machine may stall the emulator thread, whose
  // missed revolutions are skipped, not bunched, hence the lower bound of 25.
  EXPECT_GE(s.scans, 25U);
  EXPECT_LE(s.scans, 40U);
  EXPECT_EQ(s.wrong, 0U);
}

TEST(Lms200Emulator, HalfDegreeScansTakeTwoRevolutions) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const Variant v{180, 50};  // 361 beams: 732 bytes, 14.6 ms at 500 kBd < 26.7 ms
  prepare(link, v, OperatingMode::kContinuousAll);
  const Stream s = collect(link, v, 500ms);
  // 37.5 Hz for 0.5 s = 18.75 scans; 22 allows for the window's edges, 10 for a
  // stalled thread on a loaded machine.
  EXPECT_GE(s.scans, 10U);
  EXPECT_LE(s.scans, 22U);
  EXPECT_EQ(s.wrong, 0U);
}

TEST(Lms200Emulator, LineSlowerThanTheMirrorSkipsScans) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const Variant v{100, 100};  // 101 beams: 212 bytes, 55 ms at 38400 Bd > 13.3 ms
  prepare(link, v, OperatingMode::kContinuousAll, BaudRate::k38400);
  const Stream s = collect(link, v, 500ms);
  // The line carries one scan per 55 ms, i.e. one every fifth revolution: 15 Hz, about
  // 7.5 scans in 0.5 s; the upper bound is the check (the line limits the rate).
  EXPECT_GE(s.scans, 4U);
  EXPECT_LE(s.scans, 10U);
  EXPECT_EQ(s.wrong, 0U);
  EXPECT_GT(emulator.lms_counters().scans_skipped, 0U);
}

TEST(Lms200Emulator, InterlacedPartialScansAssembleIntoTheQuarterDegreeScan) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const Variant v{100, 25};
  prepare(link, v, OperatingMode::kContinuousPartial);
  InterlaceAssembler assembler(v);
  std::size_t complete = 0;
  const auto bytes = link.client.read_for(300ms);
  for (const DecoderEvent& e : link.decoder.feed(bytes)) {
    if (e.kind != DecoderEvent::Kind::kTelegram) continue;
    const Reply r = parse_reply(e.telegram);
    if (!std::holds_alternative<ScanReply>(r)) continue;
    const auto full = assembler.add(std::get<ScanReply>(r), 0.0);
    if (!full) continue;
    ++complete;
    ASSERT_EQ(full->values.size(), 401U);
    for (std::size_t j = 0; j < 401; ++j) {
      ASSERT_EQ(full->values[j], ramp_at(40.0 + 0.25 * static_cast<double>(j))) << "beam " << j;
    }
  }
  // 75 partials/s, 4 per scan: about 5 scans in 0.3 s (the first cycle may be cut).
  EXPECT_GE(complete, 3U);
}

TEST(Lms200Emulator, ContinuousAllAtQuarterDegreeSendsCompleteScans) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const Variant v{100, 25};
  prepare(link, v, OperatingMode::kContinuousAll);
  const Stream s = collect(link, v, 300ms);
  EXPECT_GE(s.scans, 3U);  // one per four revolutions: 18.75 Hz
  EXPECT_EQ(s.wrong, 0U);
}

// 0.6 s of 101-beam scans at 500 kBd with `faults` switched on once streaming.
struct FaultRun {
  Stream stream;
  DecoderCounters decoder;
  EmulatorCounters emulator;
};
FaultRun stream_with(const FaultSettings& faults, std::uint64_t seed) {
  LmsEmulatorOptions o = ramp_options();
  o.seed = seed;
  Lms200Emulator emulator(o);
  Link link(emulator);
  const Variant v{100, 100};
  prepare(link, v, OperatingMode::kContinuousAll);
  emulator.set_faults(faults);
  FaultRun run;
  run.stream = collect(link, v, 600ms);
  run.decoder = link.decoder.counters();
  run.emulator = emulator.counters();
  return run;
}

TEST(Lms200Emulator, CorruptedBytesAreCaughtByTheCrcAndNoScanIsWrong) {
  // 0.2 % per byte hits about 35 % of the 212-byte scans.
  const FaultRun run = stream_with({.corrupt_byte_probability = 0.002}, 7);
  EXPECT_GT(run.emulator.corrupted_bytes, 0U);
  EXPECT_GT(run.decoder.bad_crc, 0U);
  EXPECT_GE(run.stream.scans, 10U);  // the decoder recovers after each bad frame
  EXPECT_EQ(run.stream.wrong, 0U);
}

TEST(Lms200Emulator, DroppedBytesAreCaughtAndTheDecoderResynchronises) {
  const FaultRun run = stream_with({.drop_byte_probability = 0.002}, 11);
  EXPECT_GT(run.emulator.dropped_bytes, 0U);
  EXPECT_GT(run.decoder.resyncs, 0U);
  EXPECT_GE(run.stream.scans, 10U);
  EXPECT_EQ(run.stream.wrong, 0U);
}

TEST(Lms200Emulator, RefusedCommandIsANakWithNoReply) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  emulator.set_faults({.refuse_probability = 1.0});
  const auto events = link.request(encode_request_type(), 300ms);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].kind, DecoderEvent::Kind::kNakByte);
  EXPECT_FALSE(Link::reply(link.wait(200ms)).has_value());
  EXPECT_EQ(emulator.counters().refused_commands, 1U);
  emulator.set_faults({});
  EXPECT_TRUE(Link::reply(link.request(encode_request_type())).has_value());
}

TEST(Lms200Emulator, HostTelegramWithBadCrcIsNaked) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  auto bad = encode_request_type();
  bad.back() ^= 0x01;
  const auto events = link.request(bad, 300ms);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].kind, DecoderEvent::Kind::kNakByte);
  EXPECT_EQ(emulator.lms_counters().naks_sent, 1U);
}

TEST(Lms200Emulator, SilentDeviceSendsNothingThenRecovers) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  emulator.set_faults({.silent = true});
  link.client.write(encode_request_type());
  EXPECT_TRUE(link.client.read_for(300ms).empty());
  emulator.set_faults({});
  EXPECT_TRUE(Link::reply(link.request(encode_request_type())).has_value());
}

TEST(Lms200Emulator, DisappearsAndReturnsInItsPowerOnState) {
  Lms200Emulator emulator(ramp_options());
  {
    Link link(emulator);
    ASSERT_TRUE(Link::reply(link.request(encode_switch_baud(BaudRate::k38400))));
    link.client.set_baud(38400);
    std::this_thread::sleep_for(20ms);
    emulator.disappear();
    std::vector<std::uint8_t> rest;
    // The open port reports hang-up, as a USB-serial adapter's does when unplugged.
    EXPECT_FALSE(link.client.read_until(rest, 500ms, [](const auto&) { return false; }));
    EXPECT_NE(::access(emulator.device_path().c_str(), F_OK), 0);
    EXPECT_THROW(PtyClient(emulator.device_path(), 9600), std::system_error);
  }
  emulator.reappear();
  Link again(emulator);  // back at 9600: the baud switch did not survive
  const auto r = Link::reply(again.request(encode_request_type()));
  ASSERT_TRUE(r && std::holds_alternative<TypeReply>(*r));
  EXPECT_EQ(emulator.counters().disappearances, 1U);
}

TEST(Lms200Emulator, ResetRepliesThenSendsPowerOnAt9600) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  ASSERT_TRUE(Link::reply(link.request(encode_switch_baud(BaudRate::k38400))));
  link.client.set_baud(38400);
  std::this_thread::sleep_for(20ms);
  const auto r = Link::reply(link.request(encode_reset()));
  ASSERT_TRUE(r && std::holds_alternative<ResetReply>(*r));
  link.client.set_baud(9600);
  const auto p = Link::reply(link.wait(1000ms));
  ASSERT_TRUE(p && std::holds_alternative<PowerOnReply>(*p));
  EXPECT_EQ(std::get<PowerOnReply>(*p).text, "LMS200;30106;V02.10 ");
  EXPECT_EQ(emulator.baud(), BaudRate::k9600);
}

TEST(Lms200Emulator, ConfigurationNeedsSetupModeAndChangesUnits) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const auto read = Link::reply(link.request(encode_read_config()));
  ASSERT_TRUE(read && std::holds_alternative<ConfigReply>(*read));
  ConfigBlock config = std::get<ConfigReply>(*read).config;
  EXPECT_GE(config.bytes.size(), kMinConfigLength);
  EXPECT_EQ(config.units(), Units::kMillimetres);
  config.set_units(Units::kCentimetres);
  // Refused outside setup mode, and with a wrong password.
  auto w = Link::reply(link.request(encode_write_config(config)));
  ASSERT_TRUE(w && std::holds_alternative<ConfigWriteReply>(*w));
  EXPECT_FALSE(std::get<ConfigWriteReply>(*w).accepted);
  const auto bad = Link::reply(link.request(encode_setup_mode("WRONG_PW")));
  ASSERT_TRUE(bad && std::holds_alternative<ModeSwitchReply>(*bad));
  EXPECT_EQ(std::get<ModeSwitchReply>(*bad).result, 1);
  const auto good = Link::reply(link.request(encode_setup_mode()));
  ASSERT_TRUE(good && std::holds_alternative<ModeSwitchReply>(*good));
  EXPECT_TRUE(std::get<ModeSwitchReply>(*good).accepted());
  w = Link::reply(link.request(encode_write_config(config)));
  ASSERT_TRUE(w && std::holds_alternative<ConfigWriteReply>(*w));
  EXPECT_TRUE(std::get<ConfigWriteReply>(*w).accepted);
  const auto s = Link::reply(link.request(encode_single_scan(), 2000ms));
  ASSERT_TRUE(s && std::holds_alternative<ScanReply>(*s));
  EXPECT_EQ(std::get<ScanReply>(*s).units, Units::kCentimetres);
  EXPECT_EQ(std::get<ScanReply>(*s).values[0].value, 100);  // 1.00 m at 0 deg in cm
}

TEST(Lms200Emulator, StatusAndIncorrectCommand) {
  Lms200Emulator emulator(ramp_options());
  Link link(emulator);
  const auto st = Link::reply(link.request(encode_request_status()));
  ASSERT_TRUE(st && std::holds_alternative<StatusReply>(*st));
  EXPECT_EQ(std::get<StatusReply>(*st).software_version(), "V02.10 ");
  EXPECT_EQ(std::get<StatusReply>(*st).operating_mode(), 0x25);
  const auto bad = Link::reply(link.request(encode(kHostAddress, std::vector<std::uint8_t>{0x55})));
  ASSERT_TRUE(bad && std::holds_alternative<IncorrectCommandReply>(*bad));
  const auto unsupported = Link::reply(
      link.request(encode(kHostAddress, std::vector<std::uint8_t>{0x3B, 180, 0, 25, 0})));
  ASSERT_TRUE(unsupported && std::holds_alternative<VariantReply>(*unsupported));
  EXPECT_FALSE(std::get<VariantReply>(*unsupported).accepted);
}

}  // namespace
}  // namespace patrol::emulators
