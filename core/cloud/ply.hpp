#pragma once

#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <string_view>

#include "core/cloud/point_cloud.hpp"

namespace patrol {

/// A PLY file that cannot be read or written; the message names the source and the problem.
class PlyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Reads the vertex element of a PLY file, ASCII or binary little-endian.
///
/// x, y, z (any numeric type) become positions; red, green, blue (uchar) the colours;
/// an optional uchar `colour_valid` marks uncoloured points (as `write_ply` writes it);
/// every other scalar vertex property becomes a ScalarField of that name. Other elements
/// (faces, ...) are parsed and skipped. A truncated file, a header whose counts the data
/// does not hold, or an unknown type throws PlyError naming `source` and the problem;
/// a partial cloud is never returned.
PointCloud read_ply(std::istream& in, std::string_view source);
PointCloud read_ply(const std::filesystem::path& path);

/// Writes binary little-endian PLY: float x y z, uchar red green blue (when the cloud has
/// colour, plus uchar colour_valid when some point is uncoloured), and one float property
/// per ScalarField in order. Field names must be non-empty and free of white space.
void write_ply(std::ostream& out, const PointCloud& cloud);
/// Writes to `path` through a temporary file renamed into place, so that a crash never
/// leaves a half-written file under the final name.
void write_ply(const std::filesystem::path& path, const PointCloud& cloud);

}  // namespace patrol
