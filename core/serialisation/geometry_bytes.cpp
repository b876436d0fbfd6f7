#include "core/serialisation/geometry_bytes.hpp"

namespace patrol {

void write_transform(ByteWriter& w, const Transform& T) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) w.f64(T.linear()(r, c));
  }
  for (int r = 0; r < 3; ++r) w.f64(T.translation()[r]);
}

Transform read_transform(ByteReader& rd, const std::string& what) {
  Transform T = Transform::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = rd.f64();
  }
  for (int r = 0; r < 3; ++r) T.translation()[r] = rd.f64();
  const Eigen::Matrix3d R = T.linear();
  if (!T.matrix().allFinite() || !(R.transpose() * R).isIdentity(1e-6) || R.determinant() < 0.0) {
    throw InvalidBytes(what + " is not a rigid transform");
  }
  return T;
}

void write_cloud(ByteWriter& w, const PointCloud& c) {
  w.u64(c.size());
  w.u8(c.has_colour() ? 1 : 0);
  for (const auto& p : c.positions) {
    for (int a = 0; a < 3; ++a) w.f32(p[a]);
  }
  if (!c.has_colour()) return;
  for (std::size_t i = 0; i < c.size(); ++i) {
    w.u8(c.colours[i].r);
    w.u8(c.colours[i].g);
    w.u8(c.colours[i].b);
    w.u8(c.colour_valid[i]);
  }
}

PointCloud read_cloud(ByteReader& rd, const std::string& who) {
  PointCloud c;
  const std::uint64_t n = rd.u64();
  const bool colour = rd.u8() != 0;
  if (n > rd.remaining() / (colour ? 16 : 12)) {
    throw InvalidBytes(who + ": point count exceeds the payload");
  }
  c.positions.resize(n);
  for (auto& p : c.positions) {
    for (int a = 0; a < 3; ++a) p[a] = rd.f32();
    if (!p.allFinite()) throw InvalidBytes(who + ": point not finite");
  }
  if (colour) {
    c.colours.resize(n);
    c.colour_valid.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      c.colours[i] = {rd.u8(), rd.u8(), rd.u8()};
      c.colour_valid[i] = rd.u8();
    }
  }
  return c;
}

void write_fields(ByteWriter& w, const PointCloud& c) {
  w.u32(static_cast<std::uint32_t>(c.fields.size()));
  for (const ScalarField& f : c.fields) {
    w.str(f.name);
    for (const float v : f.values) w.f32(v);
  }
}

void read_fields(ByteReader& rd, PointCloud& c, const std::string& who) {
  const std::uint32_t n = rd.u32();
  for (std::uint32_t k = 0; k < n; ++k) {
    const std::string name = rd.str();
    if (name.empty() || c.field(name) != nullptr) {
      throw InvalidBytes(
          std::string(who).append(": field name empty or repeated (\"").append(name).append("\")"));
    }
    if (c.size() > rd.remaining() / 4)
      throw InvalidBytes(std::string(who).append(": field \"").append(name).append("\" truncated"));
    ScalarField& f = c.add_field(name);
    for (float& v : f.values) v = rd.f32();
  }
}

}  // namespace patrol
