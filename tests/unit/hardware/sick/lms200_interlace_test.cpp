#include "hardware/sick/lms200_interlace.hpp"

#include <gtest/gtest.h>

namespace patrol::sick {
namespace {

// A partial scan whose value at beam i is the complete scan's index 4 i + k, so the
// assembled scan must read 0, 1, 2, ... 400.
ScanReply partial(int k, std::size_t count) {
  ScanReply s;
  s.partial_bits = static_cast<std::uint8_t>(k);
  for (std::size_t i = 0; i < count; ++i) {
    s.values.push_back(
        decode_measurement(static_cast<std::uint16_t>(4 * i + static_cast<std::size_t>(k))));
  }
  return s;
}

void expect_identity(const AssembledScan& scan) {
  ASSERT_EQ(scan.values.size(), 401U);
  for (std::size_t j = 0; j < scan.values.size(); ++j) {
    ASSERT_EQ(scan.values[j].value, j) << "beam " << j;
  }
}

TEST(InterlaceAssembler, InterleavesFourPartialsInAnyOrderAfterTheFirst) {
  InterlaceAssembler assembler({100, 25});
  EXPECT_EQ(assembler.partial_count(0), 101U);
  EXPECT_EQ(assembler.partial_count(3), 100U);
  EXPECT_FALSE(assembler.add(partial(0, 101), 1.0));
  EXPECT_FALSE(assembler.add(partial(2, 100), 1.1));
  EXPECT_FALSE(assembler.add(partial(1, 100), 1.2));
  const auto done = assembler.add(partial(3, 100), 1.3);
  ASSERT_TRUE(done);
  expect_identity(*done);
  EXPECT_DOUBLE_EQ(done->first_stamp_s, 1.0);
  EXPECT_DOUBLE_EQ(done->last_stamp_s, 1.3);
  EXPECT_EQ(assembler.dropped_partials(), 0U);
  EXPECT_EQ(assembler.assembled(), 1U);
}

TEST(InterlaceAssembler, LostPartialNeverMixesRevolutions) {
  InterlaceAssembler assembler({100, 25});
  // Partial 3 of the first cycle is lost: the next 0 starts over, 3 partials dropped.
  EXPECT_FALSE(assembler.add(partial(0, 101), 0.0));
  EXPECT_FALSE(assembler.add(partial(1, 100), 0.1));
  EXPECT_FALSE(assembler.add(partial(2, 100), 0.2));
  EXPECT_FALSE(assembler.add(partial(0, 101), 0.4));
  EXPECT_EQ(assembler.dropped_partials(), 3U);
  // Partial 0 lost: 1..3 cannot complete anything (the open cycle is also abandoned).
  InterlaceAssembler other({100, 25});
  EXPECT_FALSE(other.add(partial(1, 100), 0.1));
  EXPECT_FALSE(other.add(partial(2, 100), 0.2));
  EXPECT_FALSE(other.add(partial(3, 100), 0.3));
  EXPECT_EQ(other.dropped_partials(), 3U);
  const auto after = [&] {
    other.add(partial(0, 101), 0.4);
    other.add(partial(1, 100), 0.5);
    other.add(partial(2, 100), 0.6);
    return other.add(partial(3, 100), 0.7);
  }();
  ASSERT_TRUE(after);
  expect_identity(*after);
}

TEST(InterlaceAssembler, RepeatedOrWrongSizedPartialAbandonsTheCycle) {
  InterlaceAssembler assembler({100, 25});
  assembler.add(partial(0, 101), 0.0);
  assembler.add(partial(1, 100), 0.1);
  EXPECT_FALSE(assembler.add(partial(1, 100), 0.2));  // repeat
  EXPECT_EQ(assembler.dropped_partials(), 3U);
  EXPECT_FALSE(assembler.add(partial(2, 100), 0.3));  // no open cycle
  EXPECT_FALSE(assembler.add(partial(0, 100), 0.4));  // partial 0 must have 101 beams
  EXPECT_EQ(assembler.dropped_partials(), 5U);
  EXPECT_EQ(assembler.assembled(), 0U);
}

TEST(InterlaceAssembler, CompleteScansPassThrough) {
  InterlaceAssembler quarter({100, 25});
  ScanReply full = partial(0, 401);
  for (std::size_t j = 0; j < 401; ++j)
    full.values[j] = decode_measurement(static_cast<std::uint16_t>(j));
  const auto a = quarter.add(full, 2.0);
  ASSERT_TRUE(a);
  expect_identity(*a);
  InterlaceAssembler half({180, 50});
  EXPECT_TRUE(half.add(partial(0, 361), 0.0));
  EXPECT_FALSE(half.add(partial(0, 181), 0.0));  // another variant's scan is not reused
  EXPECT_EQ(half.dropped_partials(), 1U);
}

}  // namespace
}  // namespace patrol::sick
