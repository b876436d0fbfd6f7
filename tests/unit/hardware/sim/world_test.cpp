#include "hardware/sim/world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "hardware/sim/rng.hpp"

namespace patrol::sim {
namespace {

using nlohmann::json;

/// A camera looking along +x from (0, 0, 1): camera z = world x, camera x = world -y,
/// camera y = world -z.
Transform looking_along_x(const Eigen::Vector3d& position) {
  Transform T = Transform::Identity();
  Eigen::Matrix3d R;
  R.col(0) = -Eigen::Vector3d::UnitY();
  R.col(1) = -Eigen::Vector3d::UnitZ();
  R.col(2) = Eigen::Vector3d::UnitX();
  T.linear() = R;
  T.translation() = position;
  return T;
}

json base_scene() {
  return json::parse(R"({
    "format": "patrol-scene", "version": 1, "name": "w",
    "materials": {
      "check": {"type": "checker", "colour": [200, 40, 40], "colour2": [40, 40, 200],
                "feature_m": 0.5, "period_m": 2.0, "texels_per_m": 100},
      "grey": {"type": "solid", "colour": [128, 128, 128]},
      "glass": {"type": "solid", "colour": [180, 200, 220]}
    },
    "objects": [
      {"name": "target", "material": "check",
       "primitives": [{"type": "quad", "centre": [3, 0, 1], "size": [2, 2], "normal": [-1, 0, 0]}]},
      {"name": "pane", "material": "glass", "window": true,
       "primitives": [{"type": "quad", "centre": [2, 0, 1], "size": [0.5, 0.5], "normal": [-1, 0, 0]}]}
    ],
    "lighting": {"ambient": 1.0, "lights": []},
    "routes": {"reference": [[0, 0, 0]], "patrol": [[0, 0, 0]]},
    "variants": {
      "dim": {"lighting": {"gain": 0.5, "tint": [1.0, 1.0, 0.5]}},
      "moved": {"edits": [{"op": "move", "object": "target", "by": {"x": 1}}]}
    }
  })");
}

TEST(World, BvhMatchesBruteForceOnRandomRays) {
  // A random clutter of all three shapes, many overlapping, some windows.
  json doc = base_scene();
  doc["objects"] = json::array();
  doc.erase("variants");
  Rng rng(42);
  for (int i = 0; i < 300; ++i) {
    json prim;
    const int kind = i % 3;
    const json centre = {rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0, 3)};
    if (kind == 0) {
      prim = {{"type", "box"},
              {"centre", centre},
              {"size", {rng.uniform(0.05, 1.5), rng.uniform(0.05, 1.5), rng.uniform(0.05, 1.5)}},
              {"rpy_deg", {rng.uniform(-90, 90), rng.uniform(-90, 90), rng.uniform(-180, 180)}}};
    } else if (kind == 1) {
      prim = {{"type", "quad"},
              {"centre", centre},
              {"size", {rng.uniform(0.1, 2), rng.uniform(0.1, 2)}},
              {"normal", {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.1, 1)}}};
    } else {
      prim = {{"type", "cylinder"},
              {"centre", centre},
              {"radius", rng.uniform(0.02, 0.6)},
              {"height", rng.uniform(0.1, 2.5)},
              {"axis", {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.1, 1)}}};
    }
    doc["objects"].push_back({{"name", "o" + std::to_string(i)},
                              {"material", "grey"},
                              {"window", i % 17 == 0},
                              {"primitives", {prim}}});
  }
  const World world = build_world(parse_scene(doc, "random"), "reference");
  ASSERT_EQ(world.primitive_count(), 300U);
  int hits = 0;
  for (int i = 0; i < 5000; ++i) {
    const Eigen::Vector3d o(rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(-1, 4));
    const Eigen::Vector3d d =
        Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    for (const RayKind kind : {RayKind::camera, RayKind::laser}) {
      const auto a = world.cast(o, d, 8.0, kind);
      const auto b = world.cast_brute_force(o, d, 8.0, kind);
      ASSERT_EQ(a.has_value(), b.has_value()) << "ray " << i;
      if (!a) continue;
      ++hits;
      // Same primitive at the same distance (identical arithmetic: exact).
      EXPECT_EQ(a->primitive, b->primitive);
      EXPECT_EQ(a->distance, b->distance);
      if (kind == RayKind::laser) {
        EXPECT_FALSE(a->window);
      }
    }
  }
  EXPECT_GT(hits, 2000);  // the test must exercise hits, not only misses
}

TEST(World, LaserPassesWindowsCameraSeesThem) {
  const World world = build_world(parse_scene(base_scene(), "w"), "reference");
  const Eigen::Vector3d o(0, 0, 1), d(1, 0, 0);
  const auto cam = world.cast(o, d, 10.0, RayKind::camera);
  ASSERT_TRUE(cam);
  EXPECT_TRUE(cam->window);
  EXPECT_EQ(world.object_name(cam->object_id), "pane");
  EXPECT_NEAR(cam->distance, 2.0, 1e-12);
  const auto laser = world.cast(o, d, 10.0, RayKind::laser);
  ASSERT_TRUE(laser);
  EXPECT_FALSE(laser->window);
  EXPECT_EQ(world.object_name(laser->object_id), "target");
  EXPECT_NEAR(laser->distance, 3.0, 1e-12);
  EXPECT_FALSE(world.cast(o, d, 2.9, RayKind::laser));  // beyond max range: no return
}

TEST(World, HitColourIsTextureAlbedo) {
  const World world = build_world(parse_scene(base_scene(), "w"), "reference");
  // Tiled textures are offset per object, so compare with the texture looked up at the
  // same surface point.
  const Eigen::Vector3d o(0, 0.6, 1.4), d(1, 0, 0);
  const auto hit = world.cast(o, d, 10.0, RayKind::laser);
  ASSERT_TRUE(hit);
  const Primitive& p = world.primitives()[static_cast<std::size_t>(hit->primitive)];
  const LocalHit local = describe_hit(p, o, d, hit->distance);
  const Rgb expected = world.texture(p.material).albedo(local.uv + p.uv_offset, local.face_size);
  EXPECT_EQ(hit->colour, expected);
  // A checker of the two colours: either one, nothing else.
  EXPECT_TRUE(expected == (Rgb{200, 40, 40}) || expected == (Rgb{40, 40, 200}));
}

TEST(World, RenderShowsTextureColourAtProjectedSpot) {
  json doc = base_scene();
  doc["objects"].erase(1);  // no pane in front
  const World world = build_world(parse_scene(doc, "w"), "reference");
  const PinholeCamera cam = PinholeCamera::from_fov(320, 240, 60.0 * M_PI / 180.0);
  const Transform T_world_camera = looking_along_x({0, 0, 1});
  RenderOptions opt;
  opt.noise_sigma = 2.0;
  const RenderLayers img = world.render_layers(cam, T_world_camera, opt);
  // Pick surface points on the target, find the checker colour there and its pixel.
  int checked = 0;
  for (double y = -0.8; y <= 0.8; y += 0.4) {
    for (double z = 0.3; z <= 1.7; z += 0.35) {
      const Eigen::Vector3d p_world(3, y, z);
      const auto px = cam.project(T_world_camera.inverse() * p_world);
      ASSERT_TRUE(px);
      const Eigen::Vector3d o = T_world_camera.translation();
      const auto hit = world.cast(o, (p_world - o).normalized(), 10.0);
      ASSERT_TRUE(hit);
      const cv::Point pixel(static_cast<int>(std::lround(px->x())),
                            static_cast<int>(std::lround(px->y())));
      // Skip pixels on a checker edge, where the pixel mixes both colours.
      const cv::Vec3b c = img.bgr.at<cv::Vec3b>(pixel);
      bool edge = false;
      for (const double dy : {-0.02, 0.02}) {
        for (const double dz : {-0.02, 0.02}) {
          const auto n = world.cast(o, (p_world + Eigen::Vector3d(0, dy, dz) - o).normalized(), 10);
          edge = edge || !(n->colour == hit->colour);
        }
      }
      if (edge) continue;
      // Ambient 1, gain 1, gamma 2.2 both ways: the printed colour, plus noise of sigma 2
      // (6 sigma bound, 1 level for the encoding table's rounding).
      EXPECT_NEAR(c[2], hit->colour.r, 13.0);
      EXPECT_NEAR(c[1], hit->colour.g, 13.0);
      EXPECT_NEAR(c[0], hit->colour.b, 13.0);
      EXPECT_EQ(img.object_id.at<int>(pixel), world.object_id("target"));
      // Depth along the optical axis is the distance in x: 3 m.
      EXPECT_NEAR(img.depth_m.at<float>(pixel), 3.0, 1e-4);
      ++checked;
    }
  }
  EXPECT_GT(checked, 10);
  // Nothing above the target: background, id -1, depth 0.
  EXPECT_EQ(img.object_id.at<int>(0, 160), -1);
  EXPECT_EQ(img.depth_m.at<float>(0, 160), 0.0F);
}

TEST(World, RenderIsDeterministicPerSeed) {
  const World world = build_world(parse_scene(base_scene(), "w"), "reference");
  const PinholeCamera cam = PinholeCamera::from_fov(160, 120, 1.0);
  const Transform T = looking_along_x({0, 0.1, 1});
  RenderOptions opt;
  opt.seed = 7;
  const cv::Mat a = world.render(cam, T, opt);
  const cv::Mat b = world.render(cam, T, opt);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  opt.seed = 8;
  const cv::Mat c = world.render(cam, T, opt);
  EXPECT_GT(cv::norm(a, c, cv::NORM_L1), 0.0);
  // Rendering in two row bands gives the same image (callers may split across threads).
  RenderLayers split;
  split.bgr.create(cam.height, cam.width, CV_8UC3);
  opt.seed = 7;
  world.render_rows(cam, T, opt, 0, 50, split);
  world.render_rows(cam, T, opt, 50, cam.height, split);
  EXPECT_EQ(cv::norm(a, split.bgr, cv::NORM_INF), 0.0);
}

TEST(World, VariantGainAndTintScaleLinearLight) {
  const Scene scene = parse_scene(base_scene(), "w");
  const World ref = build_world(scene, "reference");
  const World dim = build_world(scene, "dim");
  const PinholeCamera cam = PinholeCamera::from_fov(160, 120, 1.0);
  RenderOptions opt;
  opt.noise_sigma = 0.0;
  const cv::Mat a = ref.render(cam, looking_along_x({0, 0, 1}), opt);
  const cv::Mat b = dim.render(cam, looking_along_x({0, 0, 1}), opt);
  // Gain 0.5 in linear light is 0.5^(1/2.2) = 0.73 in code values; blue also tinted 0.5.
  const cv::Vec3b& pa = a.at<cv::Vec3b>(10, 20);
  const cv::Vec3b& pb = b.at<cv::Vec3b>(10, 20);
  for (int c = 0; c < 3; ++c) {
    const double f = c == 0 ? 0.25 : 0.5;
    // One 8-bit level of rounding on each side.
    EXPECT_NEAR(pb[c], pa[c] * std::pow(f, 1.0 / 2.2), 1.5) << "channel " << c;
  }
}

/// The base scene's materials with other objects and lighting, and no variants.
json lit_scene(const char* objects, const char* lighting) {
  json doc = base_scene();
  doc.erase("variants");
  doc["objects"] = json::parse(objects);
  doc["lighting"] = json::parse(lighting);
  return doc;
}

TEST(World, PointLightLambertAndShadow) {
  const json doc = lit_scene(R"([
    {"name": "floor", "material": "grey",
     "primitives": [{"type": "quad", "centre": [0, 0, 0], "size": [10, 10], "normal": [0, 0, 1]}]},
    {"name": "blocker", "material": "grey",
     "primitives": [{"type": "box", "centre": [3, 0, 1], "size": [0.2, 0.2, 0.2]}]}
  ])",
                             R"({"ambient": 0.1,
    "lights": [{"type": "point", "position": [0, 0, 2], "intensity": 2.0, "falloff_m": 4.0}]})");
  const World world = build_world(parse_scene(doc, "w"), "reference");
  const Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  // At (1.5, 0, 0): distance 2.5, cos = 2 / 2.5, falloff 1 / (1 + (2.5/4)^2).
  const double expected = 0.1 + 2.0 * (2.0 / 2.5) / (1.0 + std::pow(2.5 / 4.0, 2));
  EXPECT_NEAR(world.irradiance({1.5, 0, 0}, n, true).x(), expected, 1e-9);
  // (6, 0, 0) lies behind the blocker as seen from the light: ambient only with shadows.
  EXPECT_NEAR(world.irradiance({6, 0, 0}, n, true).x(), 0.1, 1e-9);
  EXPECT_GT(world.irradiance({6, 0, 0}, n, false).x(), 0.2);
}

TEST(World, BakedIrradianceInterpolatesTheExactOne) {
  const json doc = lit_scene(R"([
    {"name": "floor", "material": "grey",
     "primitives": [{"type": "quad", "centre": [0, 0, 0], "size": [6, 6], "normal": [0, 0, 1]}]},
    {"name": "crate", "material": "grey",
     "primitives": [{"type": "box", "centre": [1, 1, 0.5], "size": [0.6, 0.4, 1.0], "rpy_deg": [0, 0, 30]}]}
  ])",
                             R"({"ambient": 0.1,
    "lights": [{"type": "point", "position": [-1, -1, 2.5], "intensity": 2.0, "falloff_m": 3.0}]})");
  WorldOptions options;
  options.shadows = false;  // a smooth field: interpolation error only
  const World world = build_world(parse_scene(doc, "w"), "reference", options);
  Rng rng(3);
  int tested = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d o(rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(0.2, 2.5));
    const Eigen::Vector3d d =
        Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    const auto hit = world.cast(o, d, 20.0);
    if (!hit) continue;
    const Primitive& p = world.primitives()[static_cast<std::size_t>(hit->primitive)];
    const LocalHit local = describe_hit(p, o, d, hit->distance);
    // Outward normal: the light map stores the outside of every face.
    const Eigen::Vector3d n = surface_point(p, local.face, local.uv).second;
    const Eigen::Vector3d exact = world.irradiance(hit->point, n, false);
    const Eigen::Vector3d baked = world.baked_irradiance(hit->primitive, local);
    // Inside a face, bilinear interpolation on h = 5 cm cells errs by about h^2/8 |E''|;
    // |E''| / E < ~2 /m^2 at >= 2 m from the light: 0.06%, bounded at 0.1%. Within half a
    // cell of a face border the map holds the border cell's value (clamped), an error of
    // up to h/2 |E'|, with |E'| / E < ~1.2 /m here: 3%.
    const double h = options.lightmap_cell_m;
    const bool border =
        local.uv.minCoeff() < h / 2 || (local.face_size - local.uv).minCoeff() < h / 2;
    EXPECT_NEAR(baked.x(), exact.x(), (border ? 0.03 : 1e-3) * exact.x()) << hit->point.transpose();
    ++tested;
  }
  EXPECT_GT(tested, 400);  // about half the random rays point at the floor or the crate
}

TEST(World, ObjectIdsStableAcrossVariants) {
  const Scene scene = parse_scene(base_scene(), "w");
  const World ref = build_world(scene, "reference");
  const World moved = build_world(scene, "moved");
  EXPECT_EQ(ref.object_id("target"), moved.object_id("target"));
  const auto a = ref.cast({0, 0, 0.1}, {1, 0, 0}, 10.0);
  const auto b = moved.cast({0, 0, 0.1}, {1, 0, 0}, 10.0);
  ASSERT_TRUE(a && b);
  EXPECT_NEAR(a->distance, 3.0, 1e-12);
  EXPECT_NEAR(b->distance, 4.0, 1e-12);  // moved by 1 m
  EXPECT_EQ(a->object_id, b->object_id);
  EXPECT_EQ(a->colour, b->colour);  // the texture moves with its object
}

}  // namespace
}  // namespace patrol::sim
