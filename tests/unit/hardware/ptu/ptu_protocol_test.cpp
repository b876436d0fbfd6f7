#include "hardware/ptu/ptu_protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace patrol::ptu {
namespace {

TEST(PtuProtocol, FormatsEveryCommandWithItsDelimiter) {
  EXPECT_EQ(startup_commands(), (std::vector<std::string>{"FT ", "ED ", "CI "}));
  EXPECT_EQ(format_resolution_query(Axis::kPan), "PR ");
  EXPECT_EQ(format_resolution_query(Axis::kTilt), "TR ");
  EXPECT_EQ(format_min_query(Axis::kPan), "PN ");
  EXPECT_EQ(format_max_query(Axis::kPan), "PX ");
  EXPECT_EQ(format_min_query(Axis::kTilt), "TN ");
  EXPECT_EQ(format_max_query(Axis::kTilt), "TX ");
  EXPECT_EQ(format_position(Axis::kPan, -1234), "PP-1234 ");
  EXPECT_EQ(format_position(Axis::kTilt, 56), "TP56 ");
  EXPECT_EQ(format_position_query(Axis::kTilt), "TP ");
  EXPECT_EQ(format_speed(Axis::kPan, 1000), "PS1000 ");
  EXPECT_EQ(format_speed_query(Axis::kPan), "PS ");
  EXPECT_EQ(format_acceleration(Axis::kTilt, 2000), "TA2000 ");
  EXPECT_EQ(format_await(), "A ");
  EXPECT_EQ(format_halt(), "H ");
  EXPECT_EQ(format_halt(Axis::kPan), "HP ");
  EXPECT_EQ(format_reset(), "R ");
}

// 185.1428 arc-seconds per position is the PTU-D46's published pan resolution
// (0.0514 deg per step); limits of +-3090 steps are about +-159 deg.
const AxisCalibration kPan{185.1428, -3090, 3090};

TEST(PtuProtocol, DegreesBecomeTheNearestStep) {
  EXPECT_EQ(kPan.to_steps(0.0), 0);
  // 60 deg = 216000 arcsec / 185.1428 = 1166.67 -> 1167 steps.
  EXPECT_EQ(kPan.to_steps(60.0), 1167);
  EXPECT_EQ(kPan.to_steps(-60.0), -1167);
  EXPECT_EQ(format_position_deg(Axis::kPan, 60.0, kPan), "PP1167 ");
  // Back to degrees within half a step (0.0257 deg) of the request.
  EXPECT_NEAR(kPan.to_degrees(kPan.to_steps(60.0)), 60.0, 0.5 * kPan.degrees_per_step());
  EXPECT_EQ(format_speed_deg(Axis::kPan, 30.0, kPan), "PS583 ");  // 30 / 0.051429 = 583.3
  EXPECT_EQ(kPan.rate_to_steps(1e-6), 1);
}

TEST(PtuProtocol, RejectsAnglesOutsideTheLimitsWithAMessage) {
  EXPECT_EQ(kPan.to_steps(kPan.to_degrees(3090)), 3090);
  try {
    (void)kPan.to_steps(170.0);
    FAIL() << "170 deg accepted";
  } catch (const PtuRangeError& e) {
    EXPECT_NE(std::string(e.what()).find("170"), std::string::npos);
  }
  EXPECT_THROW((void)kPan.to_steps(std::nan("")), PtuRangeError);
  EXPECT_THROW((void)kPan.rate_to_steps(0.0), PtuRangeError);
  EXPECT_THROW((void)kPan.rate_to_steps(-1.0), PtuRangeError);
  EXPECT_THROW((void)AxisCalibration{}.to_steps(0.0), PtuRangeError);
}

TEST(PtuReplyParser, SuccessQueryAndErrorReplies) {
  PtuReplyParser parser;
  const auto replies = parser.feed("*\r\n* 185.1428\r\n*-3090\r\n! Illegal command argument\r\n");
  ASSERT_EQ(replies.size(), 4U);
  EXPECT_EQ(replies[0].kind, PtuReply::Kind::kSuccess);
  EXPECT_TRUE(replies[0].text.empty());
  EXPECT_FALSE(replies[0].number());
  EXPECT_EQ(replies[1].kind, PtuReply::Kind::kSuccess);
  ASSERT_TRUE(replies[1].number());
  EXPECT_DOUBLE_EQ(*replies[1].number(), 185.1428);
  EXPECT_FALSE(replies[1].integer());
  EXPECT_EQ(replies[2].integer(), -3090);
  EXPECT_EQ(replies[3].kind, PtuReply::Kind::kError);
  EXPECT_EQ(replies[3].text, "Illegal command argument");
  EXPECT_EQ(parser.counters().replies, 4U);
  EXPECT_EQ(parser.counters().errors, 1U);
}

TEST(PtuReplyParser, UnsolicitedLimitHitsNameTheAxis) {
  PtuReplyParser parser;
  const auto replies = parser.feed("!P\r\n!T\r\n! Maximum allowable Pan position exceeded\r\n");
  ASSERT_EQ(replies.size(), 3U);
  EXPECT_EQ(replies[0].kind, PtuReply::Kind::kLimitHit);
  EXPECT_EQ(replies[0].axis, Axis::kPan);
  EXPECT_EQ(replies[1].kind, PtuReply::Kind::kLimitHit);
  EXPECT_EQ(replies[1].axis, Axis::kTilt);
  EXPECT_EQ(replies[2].kind, PtuReply::Kind::kError);
  EXPECT_EQ(parser.counters().limit_hits, 2U);
  EXPECT_EQ(parser.counters().errors, 1U);
}

TEST(PtuReplyParser, PartialInputIsHeldUntilTheLineEnds) {
  PtuReplyParser parser;
  std::vector<PtuReply> replies;
  const std::string stream = "* 1167\r\n!P\n* Pan resolution is 185.1428 seconds arc\r";
  for (const char c : stream) parser.feed(std::string_view(&c, 1), replies);
  ASSERT_EQ(replies.size(), 3U);
  EXPECT_EQ(replies[0].integer(), 1167);
  EXPECT_EQ(replies[1].kind, PtuReply::Kind::kLimitHit);
  EXPECT_DOUBLE_EQ(*replies[2].number(), 185.1428);  // verbose form
  EXPECT_EQ(parser.buffered(), 0U);
  parser.feed("* 12", replies);
  EXPECT_EQ(replies.size(), 3U);
  EXPECT_EQ(parser.buffered(), 4U);
  parser.feed("34\n", replies);
  ASSERT_EQ(replies.size(), 4U);
  EXPECT_EQ(replies[3].integer(), 1234);
}

TEST(PtuReplyParser, EchoBeforeTheMarkerIsSkippedAndCounted) {
  // With echo on (before ED) the unit repeats the command ahead of its reply.
  PtuReplyParser parser;
  const auto replies = parser.feed("PP1167 *\r\nPR * 185.1428\r\n");
  ASSERT_EQ(replies.size(), 2U);
  EXPECT_EQ(replies[0].kind, PtuReply::Kind::kSuccess);
  EXPECT_DOUBLE_EQ(*replies[1].number(), 185.1428);
  EXPECT_EQ(parser.counters().echo_bytes, 8U);  // "PP1167" and "PR"
}

TEST(PtuReplyParser, BannerAndNoiseAreUnparsedLines) {
  PtuReplyParser parser;
  const auto replies = parser.feed("\r\nPan-Tilt Controller v2.13.4r2\r\n\r\n\x07\xff\r\n");
  ASSERT_EQ(replies.size(), 2U);
  EXPECT_EQ(replies[0].kind, PtuReply::Kind::kUnparsed);
  EXPECT_EQ(replies[0].text, "Pan-Tilt Controller v2.13.4r2");
  EXPECT_EQ(parser.counters().unparsed_lines, 2U);
}

TEST(PtuReplyParser, OverlongLineIsDroppedAndTheNextLineParses) {
  PtuReplyParser parser;
  std::vector<PtuReply> replies;
  parser.feed(std::string(10000, '7'), replies);
  EXPECT_LE(parser.buffered(), PtuReplyParser::kMaxLineLength);
  parser.feed("* 5\r\n* 6\r\n", replies);
  ASSERT_EQ(replies.size(), 1U);  // the tail of the long line ends at the first CR
  EXPECT_EQ(replies[0].integer(), 6);
  EXPECT_EQ(parser.counters().overlong_lines, 1U);
}

TEST(PtuReplyParser, NumbersWithoutDigitsAreNotNumbers) {
  PtuReply r;
  r.text = "- . +";
  EXPECT_FALSE(r.number());
  r.text = "1e999";  // out of double range
  EXPECT_FALSE(r.number());
  r.text = "+42";
  EXPECT_EQ(r.integer(), 42);
  r.text = "99999999999";
  EXPECT_FALSE(r.integer());
}

}  // namespace
}  // namespace patrol::ptu
