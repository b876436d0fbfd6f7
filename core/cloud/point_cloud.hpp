#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace patrol {

/// An 8-bit RGB colour, 0..255 per channel, as the camera delivers it.
struct Rgb {
  std::uint8_t r = 0;
  std::uint8_t g = 0;
  std::uint8_t b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

/// A named per-point float attribute (difference scores, object ids, labels).
struct ScalarField {
  std::string name;
  std::vector<float> values;  ///< one per point
};

/// A point cloud stored as a structure of arrays, so that millions of points cost
/// 12 bytes each for positions plus only the attributes a cloud actually carries.
///
/// Invariant (checked by `valid()`): `colours` and `colour_valid` are either empty
/// (no colour at all) or hold one entry per point; every field holds one value per point.
class PointCloud {
 public:
  std::vector<Eigen::Vector3f> positions;  ///< metres, in the frame the caller names
  std::vector<Rgb> colours;                ///< empty, or one per point
  /// One per point when `colours` is set: 0 where no camera saw the point, so its
  /// colour is meaningless (the acquisition leaves such points uncoloured).
  std::vector<std::uint8_t> colour_valid;
  std::vector<ScalarField> fields;

  std::size_t size() const { return positions.size(); }
  bool empty() const { return positions.empty(); }
  bool has_colour() const { return !colours.empty(); }
  bool is_coloured(std::size_t i) const { return has_colour() && colour_valid[i] != 0; }

  /// Appends a point without colour; only for clouds that carry no colour.
  void push_back(const Eigen::Vector3f& p);
  /// Appends a coloured point; `valid` false marks a point no camera saw.
  void push_back(const Eigen::Vector3f& p, Rgb c, bool valid = true);

  /// Reserves room for `n` points in every array the cloud carries.
  void reserve(std::size_t n);

  /// The field called `name`, or nullptr.
  const ScalarField* field(std::string_view name) const;
  ScalarField* field(std::string_view name);
  /// The field called `name`, created (filled with `initial`) if it does not exist.
  ScalarField& add_field(std::string_view name, float initial = 0.0F);

  /// True when every array has the length the invariant above requires.
  bool valid() const;

  /// The points whose index is in `indices`, with all their attributes.
  PointCloud select(std::span<const std::size_t> indices) const;

  /// Appends all points of `other`; both must carry the same attributes.
  void append(const PointCloud& other);
};

}  // namespace patrol
