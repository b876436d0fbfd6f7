#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "hardware/sim/geometry.hpp"
#include "hardware/sim/texture.hpp"

namespace patrol::sim {

/// A scene file that cannot be used; the message names the file, the JSON path and the
/// problem, e.g. "lab.json: /objects/3/primitives/0/size: expected 3 numbers".
class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An object's placement in the world: objects stand upright, so a position and a yaw.
struct ObjectPose {
  double x = 0.0;    ///< metres
  double y = 0.0;    ///< metres
  double z = 0.0;    ///< metres
  double yaw = 0.0;  ///< radians about +z
  /// world_from_object.
  Eigen::Isometry3d transform() const;
};

/// One primitive of an object, in the object's frame.
struct PrimitiveSpec {
  Shape shape = Shape::box;
  std::string part;  ///< optional name, so edits can address one part
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();        ///< object frame, metres
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  ///< object_from_primitive
  /// Half sizes along the primitive's axes: quad (w/2, h/2, 0), box (half extents),
  /// cylinder (radius, radius, height/2).
  Eigen::Vector3d half = Eigen::Vector3d::Zero();
  int material = -1;    ///< index into Scene::materials
  bool window = false;  ///< lasers pass through, cameras see it
};

/// A named group of primitives: a wall, a chair, a door.
struct ObjectSpec {
  std::string name;
  std::string category;  ///< free text ("chair", "wall"), for people and reports
  ObjectPose pose;
  std::vector<PrimitiveSpec> primitives;
  /// The object-frame box around all its primitives.
  OrientedBox local_bounds() const;
  /// The world-frame box around all its primitives.
  OrientedBox world_bounds() const;
};

struct Light {
  enum class Type { point, directional };
  Type type = Type::point;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();     ///< point: world, metres
  Eigen::Vector3d direction = -Eigen::Vector3d::UnitZ();  ///< directional: unit, light travel
  Eigen::Vector3d colour = Eigen::Vector3d::Ones();       ///< linear RGB multiplier
  double intensity = 1.0;  ///< irradiance factor on a surface facing the light at d = 0
  double falloff_m = 3.0;  ///< point: intensity / (1 + (d / falloff)^2)
  bool shadows = true;     ///< cast shadows (when the renderer draws shadows)
};

/// Illumination of one variant (docs/scene-format.md, "lighting").
struct Lighting {
  Eigen::Vector3d ambient = Eigen::Vector3d::Constant(0.35);  ///< linear RGB irradiance
  double gain = 1.0;                                          ///< global exposure of the variant
  Eigen::Vector3d tint = Eigen::Vector3d::Ones();             ///< global colour cast, linear RGB
  std::vector<Light> lights;
};

/// A robot pose on a route.
struct RoutePose {
  double x = 0.0;    ///< metres
  double y = 0.0;    ///< metres
  double yaw = 0.0;  ///< radians
};

/// One edit that turns the reference world into a variant.
struct Edit {
  enum class Op { move, remove, add, recolour, retexture, swap };
  Op op = Op::move;
  std::string object;              ///< the edited object (swap: the first one)
  std::string other;               ///< swap: the second object
  ObjectPose pose;                 ///< move: the new pose (absolute, after "to" or "by" is applied)
  ObjectSpec added;                ///< add: the new object
  int material = -1;               ///< recolour / retexture: the new material of the selected parts
  std::vector<std::string> parts;  ///< recolour / retexture: parts to change (empty: all)
  std::string change;              ///< ground-truth change id ("A", "b"); defaults to the object
  std::string description;         ///< free text for reports
  /// Whether a range sensor can see the change; unset: decided from geometry
  /// (ground_truth.hpp).
  std::optional<bool> geometric;
};

struct Variant {
  std::string name;
  std::string description;
  Lighting lighting;  ///< the scene's lighting with this variant's overrides applied
  std::vector<Edit> edits;
};

/// A parsed and validated scene. Every name it refers to exists.
struct Scene {
  std::string name;
  std::string source;  ///< the file (or label) it was parsed from, for messages
  std::vector<MaterialSpec> materials;
  std::vector<ObjectSpec> objects;  ///< the reference world
  Lighting lighting;                ///< the reference lighting
  std::map<std::string, std::vector<RoutePose>, std::less<>> routes;
  /// "reference" first (no edits), then the file's variants by name (JSON objects are
  /// unordered; nlohmann::json iterates keys sorted).
  std::vector<Variant> variants;
  /// Every object name of every variant, in the order that defines its stable id:
  /// reference objects in file order, then objects added by variants (in the order of
  /// `variants`, then of their edits).
  std::vector<std::string> object_names;

  const Variant* find_variant(std::string_view variant_name) const;
  const Variant& variant(std::string_view variant_name) const;  ///< throws SceneError if unknown
  const std::vector<RoutePose>& route(std::string_view route_name) const;  ///< throws SceneError
  /// The stable id of an object name, or -1.
  int object_id(std::string_view object_name) const;
  /// The objects of a variant: the reference objects with the variant's edits applied.
  std::vector<ObjectSpec> objects_of(std::string_view variant_name) const;
};

/// Parses and validates a scene; `source` names it in error messages.
Scene parse_scene(const nlohmann::json& doc, std::string_view source);
/// Reads, parses and validates a scene file; throws SceneError.
Scene load_scene(const std::filesystem::path& file);

}  // namespace patrol::sim
