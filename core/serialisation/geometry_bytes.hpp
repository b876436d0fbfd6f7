#pragma once

// Byte forms of the geometry the formats of core share (transforms, clouds), so that the
// reference model and the stored scans write them the same way.

#include <stdexcept>
#include <string>

#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"
#include "core/serialisation/byte_io.hpp"

namespace patrol {

/// Bytes that parse but describe something impossible (a non-rigid transform, a count
/// larger than the bytes left, a non-finite point); the message names it.
class InvalidBytes : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Rotation row-major then translation, 12 f64.
void write_transform(ByteWriter& w, const Transform& T);
/// Throws InvalidBytes "<what> is not a rigid transform".
Transform read_transform(ByteReader& rd, const std::string& what);

/// Positions, and colours with their validity when the cloud has them; no fields.
void write_cloud(ByteWriter& w, const PointCloud& c);
PointCloud read_cloud(ByteReader& rd, const std::string& who);

/// The cloud's scalar fields: count, then per field its name and one f32 per point.
void write_fields(ByteWriter& w, const PointCloud& c);
/// Reads write_fields' bytes into `c`, whose points are already read.
void read_fields(ByteReader& rd, PointCloud& c, const std::string& who);

}  // namespace patrol
