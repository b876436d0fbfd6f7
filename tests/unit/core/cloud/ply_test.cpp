#include "core/cloud/ply.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace patrol {
namespace {

PointCloud sample_cloud() {
  PointCloud c;
  c.push_back({1.5F, -2.25F, 0.125F}, {255, 0, 17});
  c.push_back({-0.001F, 1e6F, 3.0F}, {1, 2, 3}, false);
  c.push_back({0.0F, 0.0F, -7.5F}, {9, 8, 7});
  c.add_field("scalar_spatial").values = {0.0F, 0.5F, 1.0F};
  c.add_field("scalar_label").values = {3.0F, -1.0F, 42.0F};
  return c;
}

std::string to_bytes(const PointCloud& c) {
  std::ostringstream out(std::ios::binary);
  write_ply(out, c);
  return out.str();
}

PointCloud from_bytes(const std::string& bytes) {
  std::istringstream in(bytes, std::ios::binary);
  return read_ply(in, "test.ply");
}

std::string error_of(const std::string& bytes) {
  try {
    from_bytes(bytes);
  } catch (const PlyError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Ply, BinaryRoundTripIsExact) {
  const PointCloud c = sample_cloud();
  const PointCloud r = from_bytes(to_bytes(c));
  ASSERT_TRUE(r.valid());
  EXPECT_EQ(r.positions, c.positions);
  EXPECT_EQ(r.colours, c.colours);
  EXPECT_EQ(r.colour_valid, c.colour_valid);
  ASSERT_EQ(r.fields.size(), 2U);
  EXPECT_EQ(r.fields[0].name, "scalar_spatial");
  EXPECT_EQ(r.fields[0].values, c.fields[0].values);
  EXPECT_EQ(r.fields[1].values, c.fields[1].values);
}

TEST(Ply, WritesExactlyTheDeclaredBytes) {
  PointCloud c;
  c.push_back({0, 0, 0}, {1, 1, 1});
  c.push_back({1, 1, 1}, {2, 2, 2});
  const std::string bytes = to_bytes(c);
  const auto body = bytes.size() - (bytes.find("end_header\n") + 11);
  EXPECT_EQ(body, 2U * (12 + 3));  // all coloured: no colour_valid column
}

TEST(Ply, ReadsAsciiWithOtherTypesAndSkipsFaces) {
  const std::string text =
      "ply\r\nformat ascii 1.0\ncomment made by hand\n"
      "element vertex 2\nproperty double x\nproperty double y\nproperty int z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
      "property float intensity\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0.5 1.5 2 10 20 30 255 0.25\n-1 -2 -3 40 50 60 255 7\n3 0 1 1\n";
  const PointCloud c = from_bytes(text);
  ASSERT_EQ(c.size(), 2U);
  EXPECT_FLOAT_EQ(c.positions[1].z(), -3.0F);
  EXPECT_EQ(c.colours[1], (Rgb{40, 50, 60}));
  EXPECT_TRUE(c.is_coloured(0));
  ASSERT_NE(c.field("intensity"), nullptr);
  EXPECT_FLOAT_EQ(c.field("intensity")->values[0], 0.25F);
}

TEST(Ply, TruncatedBinaryIsAnErrorNamingTheFile) {
  const std::string bytes = to_bytes(sample_cloud());
  const std::string e = error_of(bytes.substr(0, bytes.size() - 5));
  EXPECT_NE(e.find("test.ply"), std::string::npos) << e;
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
}

TEST(Ply, HeaderThatClaimsMorePointsIsRejectedBeforeAllocating) {
  std::string bytes = to_bytes(sample_cloud());
  const auto at = bytes.find("element vertex 3");
  bytes.replace(at, 16, "element vertex 99999999999");
  const std::string e = error_of(bytes);
  EXPECT_NE(e.find("declares 99999999999 vertices"), std::string::npos) << e;
}

TEST(Ply, HeaderThatClaimsFewerPointsIsRejected) {
  std::string bytes = to_bytes(sample_cloud());
  bytes.replace(bytes.find("element vertex 3"), 16, "element vertex 2");
  EXPECT_NE(error_of(bytes).find("data continues"), std::string::npos);
}

TEST(Ply, UnknownTypesAndFormatsAreNamed) {
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n")
                .find("unknown property type 'float128'"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat binary_big_endian 1.0\nelement vertex 0\nend_header\n")
                .find("unsupported format 'binary_big_endian'"),
            std::string::npos);
  EXPECT_NE(error_of("PK\x03\x04 zip").find("not a PLY file"), std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n")
                .find("before 'end_header'"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n")
                .find("no 'y'"),
            std::string::npos);
}

TEST(Ply, BadAsciiNumbersAreNamed) {
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n";
  EXPECT_NE(error_of(head + "1 2 3\n4 five 6\n").find("bad number 'five' in vertex 1 of 2"),
            std::string::npos);
  EXPECT_NE(error_of(head + "1 2 3\n4 5\n").find("truncated"), std::string::npos);
}

TEST(Ply, FileRoundTripLeavesNoTemporary) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("patrol_ply_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "cloud.ply";
  write_ply(path, sample_cloud());
  EXPECT_EQ(read_ply(path).positions, sample_cloud().positions);
  EXPECT_FALSE(std::filesystem::exists(dir / "cloud.ply.tmp"));
  EXPECT_THROW(read_ply(dir / "missing.ply"), PlyError);
  std::filesystem::remove_all(dir);
}

TEST(Ply, RejectsFieldNamesPlyCannotHold) {
  PointCloud c;
  c.push_back({0, 0, 0});
  c.add_field("two words");
  std::ostringstream out;
  EXPECT_THROW(write_ply(out, c), PlyError);
}

}  // namespace
}  // namespace patrol
