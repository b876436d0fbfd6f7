#include "hardware/sim/world.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include "hardware/sim/rng.hpp"

namespace patrol::sim {

namespace {

constexpr int kLeafSize = 1;         // primitives per BVH leaf
constexpr double kShadowEps = 1e-6;  // metres: keeps shadow rays off their own surface

/// FNV-1a of a string: a platform-independent hash for per-object texture offsets.
std::uint64_t fnv1a(std::string_view s) {
  std::uint64_t h = 1469598103934665603ULL;
  for (const char c : s) {
    h ^= static_cast<std::uint8_t>(c);
    h *= 1099511628211ULL;
  }
  return h;
}

/// A ray prepared for box tests in float: origin and reciprocal direction.
struct FastRay {
  std::array<float, 3> o{};
  std::array<float, 3> inv{};
  explicit FastRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) {
    for (std::size_t i = 0; i < 3; ++i) {
      o[i] = static_cast<float>(origin[static_cast<Eigen::Index>(i)]);
      // A zero component gives +-inf: the slab test below then works without branches.
      inv[i] = 1.0F / static_cast<float>(dir[static_cast<Eigen::Index>(i)]);
    }
  }
};

/// Slab test: the ray's entry distance into the box if it enters within (t_min, t_max),
/// else +inf. min/max are written so that a NaN (0 * inf, a ray in a slab plane) keeps
/// the previous bound instead of rejecting the box.
inline float enter_box(const std::array<float, 3>& bmin, const std::array<float, 3>& bmax,
                       const FastRay& r, float t_min, float t_max) {
  for (std::size_t i = 0; i < 3; ++i) {
    const float t1 = (bmin[i] - r.o[i]) * r.inv[i];
    const float t2 = (bmax[i] - r.o[i]) * r.inv[i];
    const float lo = t1 < t2 ? t1 : t2;
    const float hi = t1 < t2 ? t2 : t1;
    t_min = lo > t_min ? lo : t_min;
    t_max = hi < t_max ? hi : t_max;
  }
  return t_min <= t_max ? t_min : std::numeric_limits<float>::infinity();
}

float round_down(double v) {
  const auto f = static_cast<float>(v);
  return static_cast<double>(f) <= v ? f
                                     : std::nextafter(f, -std::numeric_limits<float>::infinity());
}

float round_up(double v) {
  const auto f = static_cast<float>(v);
  return static_cast<double>(f) >= v ? f
                                     : std::nextafter(f, std::numeric_limits<float>::infinity());
}

/// The traversal stack: nodes still to visit with their entry distances.
struct StackEntry {
  int node;
  float t_enter;
};
constexpr std::size_t kStackSize = 64;  // depth bound: SAH trees of < 10^6 primitives

}  // namespace

World build_world(const Scene& scene, std::string_view variant_name, const WorldOptions& options) {
  const Variant& variant = scene.variant(variant_name);
  World world;
  world.variant_ = variant.name;
  world.lighting_ = variant.lighting;
  world.object_names_ = scene.object_names;
  world.textures_.reserve(scene.materials.size());
  using Clock = std::chrono::steady_clock;
  const auto seconds = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  const auto t0 = Clock::now();
  for (const auto& m : scene.materials) world.textures_.push_back(std::make_shared<Texture>(m));
  const auto t1 = Clock::now();

  for (const ObjectSpec& obj : scene.objects_of(variant.name)) {
    const Eigen::Isometry3d T_world_object = obj.pose.transform();
    const int id = scene.object_id(obj.name);
    const std::uint64_t name_hash = fnv1a(obj.name);
    for (std::size_t i = 0; i < obj.primitives.size(); ++i) {
      const PrimitiveSpec& spec = obj.primitives[i];
      Primitive p;
      p.shape = spec.shape;
      p.centre = T_world_object * spec.centre;
      p.rotation = T_world_object.linear() * spec.rotation;
      p.half = spec.half;
      p.object_id = id;
      p.material = spec.material;
      p.window = spec.window;
      // Where on its (periodic) texture sheet this surface lies: fixed per object and
      // part, so a moved object keeps its look and no two surfaces share a pattern.
      const std::uint64_t h = hash_coords(name_hash, i);
      p.uv_offset = {100.0 * hash_unit(h), 100.0 * hash_unit(mix64(h))};
      world.prims_.push_back(p);
    }
  }
  world.build_bvh();
  const auto t2 = Clock::now();
  world.bake_lightmaps(options);
  const auto t3 = Clock::now();
  world.build_stats_ = {seconds(t0, t1), seconds(t1, t2), seconds(t2, t3)};
  return world;
}

void World::bake_lightmaps(const WorldOptions& options) {
  face_maps_.assign(prims_.size(), {});
  lightmap_.clear();
  for (std::size_t i = 0; i < prims_.size(); ++i) {
    const Primitive& prim = prims_[i];
    for (int f = 0; f < face_count(prim.shape); ++f) {
      const Eigen::Vector2d size = face_size(prim, f);
      FaceMap& map = face_maps_[i][static_cast<std::size_t>(f)];
      const auto cells = [&](double extent) {
        return std::clamp(static_cast<int>(std::ceil(extent / options.lightmap_cell_m)), 1,
                          options.lightmap_max_cells);
      };
      map.nu = cells(size.x());
      map.nv = cells(size.y());
      map.offset = lightmap_.size();
      for (int v = 0; v < map.nv; ++v) {
        for (int u = 0; u < map.nu; ++u) {
          const Eigen::Vector2d uv((u + 0.5) * size.x() / map.nu, (v + 0.5) * size.y() / map.nv);
          const auto [p, n] = surface_point(prim, f, uv);
          lightmap_.push_back(irradiance(p, n, options.shadows).cast<float>());
        }
      }
    }
  }
}

Eigen::Vector3d World::baked_irradiance(int primitive, const LocalHit& local) const {
  const FaceMap& map =
      face_maps_[static_cast<std::size_t>(primitive)][static_cast<std::size_t>(local.face)];
  // Bilinear between cell centres, clamped at the face border.
  const double su = std::clamp(local.uv.x() / std::max(local.face_size.x(), 1e-12) * map.nu - 0.5,
                               0.0, map.nu - 1.0);
  const double sv = std::clamp(local.uv.y() / std::max(local.face_size.y(), 1e-12) * map.nv - 0.5,
                               0.0, map.nv - 1.0);
  const int u0 = std::min(static_cast<int>(su), map.nu - 1);
  const int v0 = std::min(static_cast<int>(sv), map.nv - 1);
  const int u1 = std::min(u0 + 1, map.nu - 1);
  const int v1 = std::min(v0 + 1, map.nv - 1);
  const auto fu = static_cast<float>(su - u0);
  const auto fv = static_cast<float>(sv - v0);
  const auto at = [&](int u, int v) -> const Eigen::Vector3f& {
    return lightmap_[map.offset + static_cast<std::size_t>(v * map.nu + u)];
  };
  const Eigen::Vector3f top = at(u0, v0) + fu * (at(u1, v0) - at(u0, v0));
  const Eigen::Vector3f bottom = at(u0, v1) + fu * (at(u1, v1) - at(u0, v1));
  return (top + fv * (bottom - top)).cast<double>();
}

void World::build_bvh() {
  nodes_.clear();
  if (prims_.empty()) return;
  std::vector<Aabb> bounds;
  std::vector<Eigen::Vector3d> centres;
  for (const auto& p : prims_) {
    bounds.push_back(p.bounds());
    centres.push_back(bounds.back().centre());
  }
  std::vector<int> order(prims_.size());
  std::iota(order.begin(), order.end(), 0);

  // Top-down build with the surface area heuristic over primitive centres (exact sweep
  // on each axis: the scenes have hundreds to thousands of primitives, so O(n log^2 n)
  // build time is negligible next to rendering).
  struct Task {
    int node;
    int begin;
    int end;
  };
  nodes_.push_back(Node{});
  std::vector<Task> stack{{0, 0, static_cast<int>(order.size())}};
  const auto area = [](const Aabb& b) {
    if (b.empty()) return 0.0;
    const Eigen::Vector3d e = b.max - b.min;
    return e.x() * e.y() + e.y() * e.z() + e.z() * e.x();
  };
  while (!stack.empty()) {
    const Task task = stack.back();
    stack.pop_back();
    Aabb box;
    for (int i = task.begin; i < task.end; ++i)
      box.extend(bounds[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])]);
    Node& node = nodes_[static_cast<std::size_t>(task.node)];
    for (std::size_t i = 0; i < 3; ++i) {
      // Outward rounding plus a little margin: float traversal must never cull a box
      // whose double-precision primitive the ray hits.
      const double pad = 1e-6 * (1.0 + std::abs(box.min[static_cast<Eigen::Index>(i)]) +
                                 std::abs(box.max[static_cast<Eigen::Index>(i)]));
      node.min[i] = round_down(box.min[static_cast<Eigen::Index>(i)] - pad);
      node.max[i] = round_up(box.max[static_cast<Eigen::Index>(i)] + pad);
    }
    const int n = task.end - task.begin;
    if (n <= kLeafSize) {
      node.first = task.begin;
      node.count = n;
      continue;
    }
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = 0;
    int best_split = task.begin + n / 2;
    const auto first = order.begin() + task.begin;
    const auto last = order.begin() + task.end;
    for (int axis = 0; axis < 3; ++axis) {
      std::sort(first, last, [&](int a, int b) {
        return centres[static_cast<std::size_t>(a)][axis] <
               centres[static_cast<std::size_t>(b)][axis];
      });
      std::vector<double> left_area(static_cast<std::size_t>(n));
      Aabb acc;
      for (int i = 0; i < n; ++i) {
        acc.extend(bounds[static_cast<std::size_t>(*(first + i))]);
        left_area[static_cast<std::size_t>(i)] = area(acc);
      }
      acc = Aabb{};
      for (int i = n - 1; i > 0; --i) {
        acc.extend(bounds[static_cast<std::size_t>(*(first + i))]);
        const double cost = left_area[static_cast<std::size_t>(i - 1)] * i + area(acc) * (n - i);
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = axis;
          best_split = task.begin + i;
        }
      }
    }
    std::sort(first, last, [&](int a, int b) {
      return centres[static_cast<std::size_t>(a)][best_axis] <
             centres[static_cast<std::size_t>(b)][best_axis];
    });
    const int left = static_cast<int>(nodes_.size());
    nodes_[static_cast<std::size_t>(task.node)].first = left;
    nodes_[static_cast<std::size_t>(task.node)].count = 0;
    nodes_.push_back(Node{});
    nodes_.push_back(Node{});
    stack.push_back({left, task.begin, best_split});
    stack.push_back({left + 1, best_split, task.end});
  }
  // Store the primitives in leaf order, so a leaf is a contiguous range.
  std::vector<Primitive> sorted;
  sorted.reserve(prims_.size());
  for (const int i : order) sorted.push_back(prims_[static_cast<std::size_t>(i)]);
  prims_ = std::move(sorted);
}

int World::closest(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                   double& t, bool skip_windows) const {
  if (nodes_.empty()) return -1;
  const FastRay ray(origin, dir);
  const auto f_min = static_cast<float>(t_min);
  std::array<StackEntry, kStackSize> stack{};
  std::size_t top = 0;
  const float root = enter_box(nodes_[0].min, nodes_[0].max, ray, f_min, round_up(t));
  if (root == std::numeric_limits<float>::infinity()) return -1;
  stack[top++] = {0, root};
  int best = -1;
  while (top > 0) {
    const StackEntry entry = stack[--top];
    if (static_cast<double>(entry.t_enter) > t) continue;  // a nearer hit was found since
    const Node& node = nodes_[static_cast<std::size_t>(entry.node)];
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Primitive& p = prims_[static_cast<std::size_t>(i)];
        if (skip_windows && p.window) continue;
        if (const auto hit = intersect(p, origin, dir, t_min, t)) {
          t = *hit;
          best = i;
        }
      }
      continue;
    }
    // Test both children here and push the farther first, so the nearer is visited
    // first and the farther is usually culled by the shortened t.
    const float t_far = round_up(t);
    const Node& left = nodes_[static_cast<std::size_t>(node.first)];
    const Node& right = nodes_[static_cast<std::size_t>(node.first) + 1];
    const float a = enter_box(left.min, left.max, ray, f_min, t_far);
    const float b = enter_box(right.min, right.max, ray, f_min, t_far);
    const bool a_first = a <= b;
    const float near_t = a_first ? a : b;
    const float far_t = a_first ? b : a;
    const int near_node = a_first ? node.first : node.first + 1;
    const int far_node = a_first ? node.first + 1 : node.first;
    if (far_t != std::numeric_limits<float>::infinity()) stack[top++] = {far_node, far_t};
    if (near_t != std::numeric_limits<float>::infinity()) stack[top++] = {near_node, near_t};
  }
  return best;
}

bool World::occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                     double t_max) const {
  if (nodes_.empty()) return false;
  const FastRay ray(origin, dir);
  const auto f_min = static_cast<float>(t_min);
  const float f_max = round_up(t_max);
  std::array<int, kStackSize> stack{};
  std::size_t top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[static_cast<std::size_t>(stack[--top])];
    if (enter_box(node.min, node.max, ray, f_min, f_max) ==
        std::numeric_limits<float>::infinity()) {
      continue;
    }
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Primitive& p = prims_[static_cast<std::size_t>(i)];
        if (!p.window && intersect(p, origin, dir, t_min, t_max)) return true;
      }
      continue;
    }
    stack[top++] = node.first;
    stack[top++] = node.first + 1;
  }
  return false;
}

Eigen::Vector2d World::texture_uv(const Primitive& prim, const LocalHit& local) const {
  return texture(prim.material).stretched() ? local.uv : Eigen::Vector2d(local.uv + prim.uv_offset);
}

Hit World::make_hit(int prim_index, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                    double t) const {
  const Primitive& prim = prims_[static_cast<std::size_t>(prim_index)];
  const LocalHit local = describe_hit(prim, origin, dir, t);
  Hit hit;
  hit.distance = t;
  hit.point = origin + t * dir;
  hit.normal = local.normal;
  hit.object_id = prim.object_id;
  hit.primitive = prim_index;
  hit.colour = texture(prim.material).albedo(texture_uv(prim, local), local.face_size);
  hit.window = prim.window;
  return hit;
}

std::optional<Hit> World::cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir_unit,
                               double max_range, RayKind kind) const {
  double t = max_range;
  const int prim = closest(origin, dir_unit, 0.0, t, kind == RayKind::laser);
  if (prim < 0) return std::nullopt;
  return make_hit(prim, origin, dir_unit, t);
}

std::optional<Hit> World::cast_brute_force(const Eigen::Vector3d& origin,
                                           const Eigen::Vector3d& dir_unit, double max_range,
                                           RayKind kind) const {
  double t = max_range;
  int best = -1;
  for (std::size_t i = 0; i < prims_.size(); ++i) {
    if (kind == RayKind::laser && prims_[i].window) continue;
    if (const auto hit = intersect(prims_[i], origin, dir_unit, 0.0, t)) {
      t = *hit;
      best = static_cast<int>(i);
    }
  }
  if (best < 0) return std::nullopt;
  return make_hit(best, origin, dir_unit, t);
}

Eigen::Vector3d World::irradiance(const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                  bool shadows) const {
  Eigen::Vector3d e = lighting_.ambient;
  const Eigen::Vector3d start = p + kShadowEps * 10.0 * n;
  for (const Light& light : lighting_.lights) {
    Eigen::Vector3d to_light;
    double distance = 1e3;  // a directional light is "far": shadow rays test this long
    double falloff = 1.0;
    if (light.type == Light::Type::point) {
      to_light = light.position - p;
      distance = to_light.norm();
      if (distance < 1e-9) continue;
      to_light /= distance;
      const double q = distance / light.falloff_m;
      falloff = 1.0 / (1.0 + q * q);
    } else {
      to_light = -light.direction;
    }
    const double cos_theta = n.dot(to_light);  // Lambert's cosine law
    if (cos_theta <= 0.0) continue;
    if (shadows && light.shadows && occluded(start, to_light, kShadowEps, distance - 1e-4)) {
      continue;
    }
    e += light.colour * (light.intensity * cos_theta * falloff);
  }
  return e;
}

cv::Mat World::render(const PinholeCamera& camera, const Transform& T_world_camera,
                      const RenderOptions& options) const {
  RenderLayers out;
  out.bgr.create(camera.height, camera.width, CV_8UC3);
  render_rows(camera, T_world_camera, options, 0, camera.height, out);
  return out.bgr;
}

RenderLayers World::render_layers(const PinholeCamera& camera, const Transform& T_world_camera,
                                  const RenderOptions& options) const {
  RenderLayers out;
  out.bgr.create(camera.height, camera.width, CV_8UC3);
  out.object_id.create(camera.height, camera.width, CV_32S);
  out.depth_m.create(camera.height, camera.width, CV_32F);
  render_rows(camera, T_world_camera, options, 0, camera.height, out);
  return out;
}

void World::render_rows(const PinholeCamera& camera, const Transform& T_world_camera,
                        const RenderOptions& options, int row_begin, int row_end,
                        RenderLayers& out) const {
  // Output encoding through a table: linear 0..1 in 2^16 steps to 8-bit code values
  // (about 1 ms to fill, far cheaper than three pow() per pixel).
  constexpr int kLut = 1 << 16;
  std::vector<float> encode(kLut + 1);
  for (int i = 0; i <= kLut; ++i) {
    encode[static_cast<std::size_t>(i)] =
        static_cast<float>(255.0 * std::pow(static_cast<double>(i) / kLut, 1.0 / options.gamma));
  }
  const Eigen::Matrix3d R = T_world_camera.linear();
  const Eigen::Vector3d origin = T_world_camera.translation();
  const Eigen::Vector3d scale =
      lighting_.tint * (lighting_.gain * options.exposure);  // variant gain, tint, exposure
  const cv::Vec3b background(options.background.b, options.background.g, options.background.r);
  // Irwin-Hall: the sum of four uniforms has variance 4/12; scale it to the noise sigma.
  const double noise_scale = options.noise_sigma / std::sqrt(4.0 / 12.0);
  const bool want_ids = !out.object_id.empty();
  const bool want_depth = !out.depth_m.empty();

  for (int v = row_begin; v < row_end; ++v) {
    auto* row = out.bgr.ptr<cv::Vec3b>(v);
    auto* id_row = want_ids ? out.object_id.ptr<int>(v) : nullptr;
    auto* depth_row = want_depth ? out.depth_m.ptr<float>(v) : nullptr;
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d d_cam((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
      const double d_norm = d_cam.norm();
      const Eigen::Vector3d dir = R * (d_cam / d_norm);
      double t = options.max_range_m;
      const int prim_index = closest(origin, dir, 0.0, t, false);
      Eigen::Vector3d linear = Eigen::Vector3d::Zero();
      if (prim_index < 0) {
        row[u] = background;
        if (want_ids) id_row[u] = -1;
        if (want_depth) depth_row[u] = 0.0F;
        if (options.noise_sigma <= 0.0) continue;
        linear = Eigen::Vector3f(srgb_to_linear(background[2]), srgb_to_linear(background[1]),
                                 srgb_to_linear(background[0]))
                     .cast<double>();
      } else {
        const Primitive& prim = prims_[static_cast<std::size_t>(prim_index)];
        const LocalHit local = describe_hit(prim, origin, dir, t);
        // Footprint of one pixel on the surface: distance times the pixel's angle,
        // stretched by the obliquity (clamped so grazing views do not blur to nothing).
        const double cos_view = std::max(0.2, -local.normal.dot(dir));
        const double footprint = t / (camera.fx * d_norm * d_norm) / cos_view;
        const Eigen::Vector3f albedo =
            texture(prim.material).sample(texture_uv(prim, local), local.face_size, footprint);
        linear = albedo.cast<double>()
                     .cwiseProduct(baked_irradiance(prim_index, local))
                     .cwiseProduct(scale);
        if (want_ids) id_row[u] = prim.object_id;
        if (want_depth) depth_row[u] = static_cast<float>(t / d_norm);
      }
      // Sensor noise: hashed per pixel and channel, so it does not depend on row order.
      const std::uint64_t h =
          hash_coords(options.seed, static_cast<std::uint64_t>(v), static_cast<std::uint64_t>(u));
      cv::Vec3b& px = row[u];
      for (int c = 0; c < 3; ++c) {
        const double value = std::clamp(linear[2 - c], 0.0, 1.0);
        double code = static_cast<double>(encode[static_cast<std::size_t>(value * kLut)]);
        if (options.noise_sigma > 0.0) {
          const std::uint64_t r = mix64(h + static_cast<std::uint64_t>(c));
          double sum = 0.0;
          for (unsigned k = 0; k < 4; ++k) sum += static_cast<double>((r >> (16U * k)) & 0xFFFFU);
          code += noise_scale * (sum / 65536.0 - 2.0);
        }
        px[c] = cv::saturate_cast<std::uint8_t>(code);
      }
    }
  }
}

const std::string& World::object_name(int id) const {
  static const std::string kNone;
  if (id < 0 || static_cast<std::size_t>(id) >= object_names_.size()) return kNone;
  return object_names_[static_cast<std::size_t>(id)];
}

int World::object_id(std::string_view name) const {
  const auto it = std::find(object_names_.begin(), object_names_.end(), name);
  return it == object_names_.end() ? -1 : static_cast<int>(it - object_names_.begin());
}

}  // namespace patrol::sim
