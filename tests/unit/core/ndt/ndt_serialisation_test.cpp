#include <gtest/gtest.h>

#include <boost/crc.hpp>
#include <cstring>
#include <random>

#include "core/ndt/colour_ndt.hpp"
#include "tests/unit/core/ndt/ndt_test_scenes.hpp"

namespace patrol {
namespace {

using ndt_test::add_patch;
using ndt_test::solid;
using Kind = NdtFormatError::Kind;

// A floor with a two-coloured rug and a wall, so the model has splits, coloured and
// uncoloured Gaussians; non-default parameters, so that they must travel too.
ColourNdt sample_model() {
  std::mt19937 rng(21);
  PointCloud cloud;
  const auto rug = [](double u, double) { return u < 0.5 ? Rgb{200, 40, 40} : Rgb{40, 40, 200}; };
  add_patch(cloud, rng, 4000, {0, 0, 0.1}, {1.0, 0, 0}, {0, 1.0, 0}, 0.003, rug, 3.0);
  add_patch(cloud, rng, 2000, {0, 0.98, 0}, {1.0, 0, 0}, {0, 0, 1.0}, 0.003, solid({90, 90, 90}),
            3.0);
  for (std::size_t i = 4000; i < 4600; ++i) cloud.colour_valid[i] = 0;
  NdtParams p;
  p.cell_size = 0.4;
  p.colour_split_criterion = SplitCriterion::kVariance;
  p.max_eigenvalue_ratio = 500.0;
  p.query.neighbours = NeighbourCandidates::kNearCorner;
  p.query.spatial_tolerance = 1.25;
  p.query.colour_tolerance = 1.75;
  return build_colour_ndt(cloud, p).model;
}

void expect_same(const NdtGaussian& a, const NdtGaussian& b) {
  EXPECT_EQ(a.cell, b.cell);
  EXPECT_EQ(a.point_count, b.point_count);
  EXPECT_EQ(a.mean, b.mean);
  EXPECT_EQ(a.covariance, b.covariance);
  EXPECT_EQ(a.colour_point_count, b.colour_point_count);
  EXPECT_EQ(a.colour_mean, b.colour_mean);
  EXPECT_EQ(a.colour_covariance, b.colour_covariance);
}

TEST(NdtSerialisation, RoundTripIsExact) {
  const ColourNdt model = sample_model();
  ASSERT_GT(model.gaussians().size(), 10U);
  const std::vector<std::uint8_t> bytes = model.serialise();
  const ColourNdt back = ColourNdt::deserialise(bytes);
  ASSERT_EQ(back.gaussians().size(), model.gaussians().size());
  for (std::size_t i = 0; i < model.gaussians().size(); ++i) {
    expect_same(back.gaussians()[i], model.gaussians()[i]);
  }
  EXPECT_EQ(back.params().cell_size, 0.4);
  EXPECT_EQ(back.params().colour_split_criterion, SplitCriterion::kVariance);
  EXPECT_EQ(back.params().max_eigenvalue_ratio, 500.0);
  EXPECT_EQ(back.params().query.neighbours, NeighbourCandidates::kNearCorner);
  EXPECT_EQ(back.params().query.spatial_tolerance, 1.25);
  EXPECT_EQ(back.params().query.colour_tolerance, 1.75);
  EXPECT_EQ(back.cell_count(), model.cell_count());
  EXPECT_EQ(back.serialise(), bytes);
  // Compact: header + params + at most 144 bytes per Gaussian (108 without colour, of
  // which 52 are the extents of its points).
  EXPECT_LE(bytes.size(), 108U + 144U * model.gaussians().size());
  for (std::size_t i = 0; i < model.gaussians().size(); ++i) {
    EXPECT_EQ(back.gaussians()[i].extent_low, model.gaussians()[i].extent_low);
    EXPECT_EQ(back.gaussians()[i].box_high, model.gaussians()[i].box_high);
    EXPECT_EQ(back.gaussians()[i].across_half_width, model.gaussians()[i].across_half_width);
  }

  // The scores of the loaded model are bit for bit those of the original.
  std::mt19937 rng(22);
  PointCloud probes;
  add_patch(probes, rng, 500, {-0.2, -0.2, 0.0}, {1.4, 0, 0}, {0, 1.4, 0.5}, 0.0,
            solid({200, 40, 40}));
  const NdtScores a = model.query(probes);
  const NdtScores b = back.query(probes);
  EXPECT_EQ(std::memcmp(a.spatial.data(), b.spatial.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(a.colour.data(), b.colour.data(), a.size() * sizeof(float)), 0);
  EXPECT_EQ(a.spatial_status, b.spatial_status);
  EXPECT_EQ(a.colour_status, b.colour_status);
}

TEST(NdtSerialisation, EmptyModelRoundTrips) {
  const ColourNdt empty;
  const ColourNdt back = ColourNdt::deserialise(empty.serialise());
  EXPECT_TRUE(back.empty());
}

Kind kind_of(const std::vector<std::uint8_t>& bytes) {
  try {
    ColourNdt::deserialise(bytes);
  } catch (const NdtFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("NDT model"), std::string::npos);
    return e.kind();
  }
  ADD_FAILURE() << "bytes accepted";
  return Kind::kInvalid;
}

// Rewrites the header's CRC so a change to the payload reaches the content checks.
void reseal(std::vector<std::uint8_t>& bytes) {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data() + 20, bytes.size() - 20);
  const std::uint32_t v = crc.checksum();
  for (int i = 0; i < 4; ++i)
    bytes[16 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}

TEST(NdtSerialisation, RejectsCorruptedBytes) {
  const std::vector<std::uint8_t> good = sample_model().serialise();
  EXPECT_EQ(kind_of({}), Kind::kTruncated);
  EXPECT_EQ(kind_of({good.begin(), good.begin() + 10}), Kind::kTruncated);
  EXPECT_EQ(kind_of({good.begin(), good.end() - 1}), Kind::kTruncated);

  std::vector<std::uint8_t> b = good;
  b[0] = 'X';
  EXPECT_EQ(kind_of(b), Kind::kBadMagic);
  b = good;
  b[4] = 3;  // version 3: one tolerance for both supports (the model must be built again)
  EXPECT_EQ(kind_of(b), Kind::kUnsupportedVersion);
  b[4] = 5;
  EXPECT_EQ(kind_of(b), Kind::kUnsupportedVersion);
  // Any single flipped bit of the payload: CRC-32 detects all of them.
  for (std::size_t at : {std::size_t{20}, good.size() / 2, good.size() - 1}) {
    b = good;
    b[at] ^= 0x10;
    EXPECT_EQ(kind_of(b), Kind::kChecksumMismatch) << "at " << at;
  }
  b = good;
  b.push_back(0);
  EXPECT_EQ(kind_of(b), Kind::kInvalid);  // trailing byte

  // Sealed but wrong content: the first Gaussian's covariance xx (payload offset 115:
  // 79 bytes of parameters, 8 of count, 12 of cell, 4 of points, 12 of mean) set to -1.
  b = good;
  const float minus_one = -1.0F;
  std::memcpy(b.data() + 20 + 115, &minus_one, 4);
  reseal(b);
  EXPECT_EQ(kind_of(b), Kind::kInvalid);
  // The first Gaussian's extent_low.x (payload offset 139: 24 bytes of covariance
  // after it) set to +1: the support would not hold the mean.
  b = good;
  const float plus_one = 1.0F;
  std::memcpy(b.data() + 20 + 139, &plus_one, 4);
  reseal(b);
  EXPECT_EQ(kind_of(b), Kind::kInvalid);
  // An unknown split criterion (payload offset 13).
  b = good;
  b[20 + 13] = 7;
  reseal(b);
  EXPECT_EQ(kind_of(b), Kind::kInvalid);
}

}  // namespace
}  // namespace patrol
