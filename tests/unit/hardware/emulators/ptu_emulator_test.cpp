#include "hardware/emulators/ptu_emulator.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "tests/unit/hardware/emulators/pty_client.hpp"

namespace patrol::emulators {
namespace {

using namespace patrol::ptu;
using testing::PtyClient;
using namespace std::chrono_literals;

struct Link {
  explicit Link(PtuEmulator& emulator) : client(emulator.device_path(), 9600) {}

  /// Sends `text` and reads until `n` replies (success/error/limit lines) or timeout.
  std::vector<PtuReply> exchange(std::string_view text, std::size_t n,
                                 std::chrono::milliseconds timeout = 1000ms) {
    client.write(text);
    return wait(n, timeout);
  }
  std::vector<PtuReply> wait(std::size_t n, std::chrono::milliseconds timeout = 1000ms) {
    std::vector<PtuReply> replies;
    std::vector<std::uint8_t> raw;
    std::size_t fed = 0;
    client.read_until(raw, timeout, [&](const std::vector<std::uint8_t>& all) {
      parser.feed(
          std::string_view(reinterpret_cast<const char*>(all.data()) + fed, all.size() - fed),
          replies);
      fed = all.size();
      std::size_t counted = 0;
      for (const PtuReply& r : replies) counted += r.kind != PtuReply::Kind::kUnparsed;
      return counted >= n;
    });
    std::erase_if(replies, [](const PtuReply& r) { return r.kind == PtuReply::Kind::kUnparsed; });
    return replies;
  }
  void startup() {
    std::string all;
    for (const std::string& c : startup_commands()) all += c;
    const auto replies = exchange(all, 3);
    ASSERT_EQ(replies.size(), 3U);
    for (const PtuReply& r : replies) ASSERT_EQ(r.kind, PtuReply::Kind::kSuccess);
  }
  PtyClient client;
  PtuReplyParser parser;
};

TEST(PtuEmulator, StartupSequenceTurnsEchoAndVerboseOff) {
  PtuEmulator emulator;
  EXPECT_TRUE(emulator.echo());
  Link link(emulator);
  link.startup();
  EXPECT_FALSE(emulator.echo());
  EXPECT_TRUE(emulator.terse());
  // "FT " and "ED " were echoed before echo went off.
  EXPECT_EQ(link.parser.counters().echo_bytes, 4U);
}

TEST(PtuEmulator, ResolutionAndLimitQueries) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  const auto r = link.exchange("PR TR PN PX TN TX ", 6);
  ASSERT_EQ(r.size(), 6U);
  EXPECT_DOUBLE_EQ(*r[0].number(), 185.1428);
  EXPECT_DOUBLE_EQ(*r[1].number(), 46.2857);
  EXPECT_EQ(r[2].integer(), -3090);
  EXPECT_EQ(r[3].integer(), 3090);
  EXPECT_EQ(r[4].integer(), -3270);
  EXPECT_EQ(r[5].integer(), 2180);
}

TEST(PtuEmulator, VerboseRepliesStillParse) {
  PtuEmulator emulator;
  Link link(emulator);
  const auto r = link.exchange("ED PR ", 2);  // verbose feedback as after power-on
  ASSERT_EQ(r.size(), 2U);
  EXPECT_NE(r[1].text.find("seconds arc per position"), std::string::npos);
  EXPECT_DOUBLE_EQ(*r[1].number(), 185.1428);
}

TEST(PtuEmulator, AwaitRepliesWhenTheMoveIsDone) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  // Commands end with CR as well as with space.
  ASSERT_EQ(link.exchange("PS1000\r", 1).at(0).kind, PtuReply::Kind::kSuccess);
  const auto start = Clock::now();
  const auto r = link.exchange("PP300 A PP ", 3);
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  ASSERT_EQ(r.size(), 3U);
  EXPECT_EQ(r[0].kind, PtuReply::Kind::kSuccess);
  EXPECT_EQ(r[1].kind, PtuReply::Kind::kSuccess);
  EXPECT_EQ(r[2].integer(), 300);  // the query waited behind "A"
  // 300 steps at 1000 steps/s = 0.3 s, plus ~20 bytes at 9600 Bd (21 ms) and the
  // emulator's 2 ms tick. The upper bound only guards against "A" waiting for something
  // else; it leaves 250 ms for a loaded 2-core machine stalling a thread.
  EXPECT_GT(elapsed, 0.3);
  EXPECT_LT(elapsed, 0.6);
}

TEST(PtuEmulator, PositionBeyondLimitIsAnErrorAndNoMotion) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  const auto r = link.exchange("PP4000 TP-4000 ", 2);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_EQ(r[0].kind, PtuReply::Kind::kError);
  EXPECT_NE(r[0].text.find("Maximum"), std::string::npos);
  EXPECT_EQ(r[1].kind, PtuReply::Kind::kError);
  EXPECT_NE(r[1].text.find("Minimum"), std::string::npos);
  EXPECT_EQ(emulator.position_steps(Axis::kPan), 0.0);
  const auto bad = link.exchange("XY PPabc ", 2);
  ASSERT_EQ(bad.size(), 2U);
  EXPECT_EQ(bad[0].kind, PtuReply::Kind::kError);
  EXPECT_EQ(bad[1].kind, PtuReply::Kind::kError);
}

TEST(PtuEmulator, HaltStopsMidway) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  ASSERT_EQ(link.exchange("PP2000 ", 1).size(), 1U);
  std::this_thread::sleep_for(200ms);
  ASSERT_EQ(link.exchange("H ", 1).size(), 1U);
  const auto p = link.exchange("PP ", 1);
  ASSERT_EQ(p.size(), 1U);
  // About 200 ms at 1000 steps/s plus transfer times: well short of 2000.
  EXPECT_GT(*p[0].integer(), 100);
  EXPECT_LT(*p[0].integer(), 600);
}

TEST(PtuEmulator, UnsolicitedLimitHit) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  emulator.inject_limit_hit(Axis::kTilt);
  const auto r = link.wait(1);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].kind, PtuReply::Kind::kLimitHit);
  EXPECT_EQ(r[0].axis, Axis::kTilt);
}

TEST(PtuEmulator, ResetTakesItsTimeThenReplies) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  ASSERT_EQ(link.exchange("PP100 A ", 2).size(), 2U);
  const auto start = Clock::now();
  const auto r = link.exchange("R PP ", 2);
  ASSERT_EQ(r.size(), 2U);
  EXPECT_GE(std::chrono::duration<double>(Clock::now() - start).count(), 0.3);
  EXPECT_EQ(r[1].integer(), 0);
}

TEST(PtuEmulator, RefusedCommandsAndSilence) {
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  emulator.set_faults({.refuse_probability = 1.0});
  auto r = link.exchange("PP100 ", 1);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].kind, PtuReply::Kind::kError);
  emulator.set_faults({.silent = true});
  EXPECT_TRUE(link.exchange("PP ", 1, 300ms).empty());
  emulator.set_faults({});
  r = link.exchange("PP ", 1);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].integer(), 0);
}

TEST(PtuEmulator, CorruptedAndDroppedBytesNeverWedgeTheParser) {
  // ASCII replies carry no checksum: corruption can only be caught by plausibility in
  // the driver. What must hold here is that the parser keeps framing lines.
  PtuEmulator emulator;
  Link link(emulator);
  link.startup();
  emulator.set_faults({.corrupt_byte_probability = 0.05, .drop_byte_probability = 0.05});
  std::string many;
  for (int i = 0; i < 40; ++i) many += "PR ";
  // 120 bytes in (125 ms at 9600 Bd) and 40 replies of 12 bytes out (500 ms): wait
  // long enough that no reply of these is still on the line for the check below.
  link.exchange(many, 40, 1500ms);
  emulator.set_faults({});
  link.exchange("\r", 0, 100ms);  // end any line a dropped LF left open
  const auto r = link.exchange("PN ", 1);
  ASSERT_EQ(r.size(), 1U);
  EXPECT_EQ(r[0].integer(), -3090);
  EXPECT_GT(emulator.counters().corrupted_bytes + emulator.counters().dropped_bytes, 0U);
}

TEST(PtuEmulator, DisappearsAndReturnsWithEchoOnAgain) {
  PtuEmulator emulator;
  {
    Link link(emulator);
    link.startup();
    emulator.disappear();
    std::vector<std::uint8_t> rest;
    EXPECT_FALSE(link.client.read_until(rest, 500ms, [](const auto&) { return false; }));
  }
  emulator.reappear();
  EXPECT_TRUE(emulator.echo());
  Link again(emulator);
  again.startup();                                        // banner and echoes are tolerated
  EXPECT_GE(again.parser.counters().unparsed_lines, 1U);  // the banner
}

}  // namespace
}  // namespace patrol::emulators
