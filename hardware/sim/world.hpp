#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/camera/pinhole_camera.hpp"
#include "core/cloud/point_cloud.hpp"
#include "core/cloud/transform.hpp"
#include "hardware/sim/geometry.hpp"
#include "hardware/sim/scene.hpp"
#include "hardware/sim/texture.hpp"

namespace patrol::sim {

/// Who casts a ray: a laser passes through windows, a camera sees them.
enum class RayKind : std::uint8_t { camera, laser };

/// The nearest surface along a ray.
struct Hit {
  double distance = 0.0;                             ///< metres along the unit ray
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< world frame
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< world frame, unit, facing the ray
  int object_id = -1;   ///< stable across variants; World::object_name gives the name
  int primitive = -1;   ///< index into World::primitives()
  Rgb colour;           ///< printed albedo at the hit (finest texture level), sRGB
  bool window = false;  ///< the surface is a window (only camera rays stop on one)
};

/// How the camera image is formed (World::render).
struct RenderOptions {
  double noise_sigma = 2.0;  ///< Gaussian sensor noise, std in 8-bit levels, per channel
  std::uint64_t seed = 0;    ///< noise seed: same seed, same image
  double gamma = 2.2;        ///< output encoding; albedos decode with 2.2
  double exposure = 1.0;     ///< multiplies the variant's lighting gain
  Rgb background{0, 0, 0};   ///< where no surface lies within `max_range_m`
  double max_range_m = 100.0;
};

/// How a world is prepared (build_world).
struct WorldOptions {
  /// Shadows from lights that cast them. Irradiance is view-independent, so it is baked
  /// once per world into per-face light maps (shadow rays at build time, none per pixel):
  /// images from different viewpoints agree, and rendering cost does not grow with lights.
  bool shadows = true;
  double lightmap_cell_m = 0.05;  ///< light map sample spacing on every face, metres
  int lightmap_max_cells = 400;   ///< per face side: bounds memory for huge faces
};

/// Where build_world spent its time (wall clock, seconds): for benchmarks and logs.
struct WorldBuildStats {
  double textures_s = 0.0;   ///< generating every material's texture and mip pyramid
  double bvh_s = 0.0;        ///< flattening the objects and building the BVH
  double lightmaps_s = 0.0;  ///< baking the light maps (shadow rays)
};

/// A rendered view: colour and, on request, the ground truth behind every pixel.
struct RenderLayers {
  cv::Mat bgr;        ///< CV_8UC3
  cv::Mat object_id;  ///< CV_32S, stable object id per pixel, -1 where nothing was hit
  cv::Mat depth_m;    ///< CV_32F, depth along the optical axis (metres), 0 where no hit
};

/// The world of one scene variant, flattened into primitives with a bounding volume
/// hierarchy. Immutable after build_world, so cast and render may run on many threads.
class World {
 public:
  /// The nearest surface hit by the ray `origin + t dir_unit`, 0 < t < max_range, or
  /// nullopt. Laser rays pass through windows.
  std::optional<Hit> cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir_unit,
                          double max_range, RayKind kind = RayKind::camera) const;
  /// The same by testing every primitive: the reference the BVH is tested against.
  std::optional<Hit> cast_brute_force(const Eigen::Vector3d& origin,
                                      const Eigen::Vector3d& dir_unit, double max_range,
                                      RayKind kind = RayKind::camera) const;

  /// The camera image seen from `T_world_camera` (OpenCV camera frame: x right, y down,
  /// z forward): textured Lambertian shading under the variant's lights, with its gain
  /// and tint, gamma and seeded sensor noise.
  cv::Mat render(const PinholeCamera& camera, const Transform& T_world_camera,
                 const RenderOptions& options = {}) const;
  /// The same with the per-pixel object id and depth (ground truth for image crops).
  RenderLayers render_layers(const PinholeCamera& camera, const Transform& T_world_camera,
                             const RenderOptions& options = {}) const;
  /// Renders rows [row_begin, row_end) into `out` (allocated by the caller with the
  /// camera's size; object_id / depth_m may be empty to skip them). Rows are
  /// independent and noise is hashed per pixel, so callers may split an image across
  /// threads and get the same image.
  void render_rows(const PinholeCamera& camera, const Transform& T_world_camera,
                   const RenderOptions& options, int row_begin, int row_end,
                   RenderLayers& out) const;

  /// Linear RGB irradiance reaching world point `p` with unit normal `n` (ambient plus
  /// lights, with shadows if asked), before the gain and tint: computed exactly.
  Eigen::Vector3d irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                             bool shadows) const;
  /// The irradiance the renderer uses at a hit: interpolated from the baked light map.
  Eigen::Vector3d baked_irradiance(int primitive, const LocalHit& local) const;
  std::size_t lightmap_samples() const { return lightmap_.size(); }
  const WorldBuildStats& build_stats() const { return build_stats_; }

  const std::string& object_name(int id) const;  ///< "" for an unknown id
  int object_id(std::string_view name) const;    ///< -1 if the scene has no such object
  const std::vector<std::string>& object_names() const { return object_names_; }
  const std::vector<Primitive>& primitives() const { return prims_; }
  std::size_t primitive_count() const { return prims_.size(); }
  std::size_t bvh_node_count() const { return nodes_.size(); }
  const std::string& variant() const { return variant_; }
  const Lighting& lighting() const { return lighting_; }
  const Texture& texture(int material) const {
    return *textures_[static_cast<std::size_t>(material)];
  }

 private:
  friend World build_world(const Scene& scene, std::string_view variant,
                           const WorldOptions& options);

  /// A BVH node in 32 bytes: float bounds (rounded outwards, so a float box always
  /// contains its double-precision contents) halve memory traffic during traversal.
  struct Node {
    std::array<float, 3> min{};
    std::array<float, 3> max{};
    int first = 0;  ///< leaf: first primitive; inner: index of the left child (right = +1)
    int count = 0;  ///< primitives in a leaf, 0 for an inner node
  };

  /// Light map of one face: nu x nv samples at cell centres, row-major from `offset`.
  struct FaceMap {
    int nu = 0;
    int nv = 0;
    std::size_t offset = 0;
  };

  void build_bvh();
  void bake_lightmaps(const WorldOptions& options);
  /// Index of the nearest primitive hit in (t_min, t_max) and its distance in `t`, or -1.
  int closest(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double& t,
              bool skip_windows) const;
  /// True when anything but a window lies on the ray in (t_min, t_max).
  bool occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                double t_max) const;
  Hit make_hit(int prim, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t) const;
  Eigen::Vector2d texture_uv(const Primitive& prim, const LocalHit& local) const;

  std::string variant_;
  std::vector<Primitive> prims_;
  std::vector<Node> nodes_;
  std::vector<std::shared_ptr<const Texture>> textures_;  ///< one per scene material
  std::vector<std::string> object_names_;
  Lighting lighting_;
  std::vector<std::array<FaceMap, 6>> face_maps_;  ///< per primitive, per face
  std::vector<Eigen::Vector3f> lightmap_;          ///< linear RGB irradiance samples
  WorldBuildStats build_stats_;
};

/// The world of `variant` of `scene` (throws SceneError for an unknown variant).
World build_world(const Scene& scene, std::string_view variant, const WorldOptions& options = {});

}  // namespace patrol::sim
