#include "hardware/sim/scene.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>

#include "hardware/sim/ground_truth.hpp"

namespace patrol::sim {
namespace {

using nlohmann::json;

json minimal() {
  return json::parse(R"({
    "format": "patrol-scene", "version": 1, "name": "t",
    "materials": {
      "grey": {"type": "solid", "colour": [128, 128, 128]},
      "red": {"type": "solid", "colour": [200, 30, 30]},
      "blue": {"type": "solid", "colour": [30, 30, 200]}
    },
    "templates": {
      "crate": {"category": "box", "material": "paint",
                "primitives": [{"type": "box", "part": "body", "centre": [0, 0, 0.25],
                                "size": [0.4, 0.4, 0.5]}]}
    },
    "objects": [
      {"name": "floor", "material": "grey",
       "primitives": [{"type": "quad", "centre": [0, 0, 0], "size": [4, 4], "normal": [0, 0, 1]}]},
      {"name": "crate_red", "template": "crate", "material_map": {"paint": "red"},
       "pose": {"x": 1, "y": 0}},
      {"name": "crate_blue", "template": "crate", "material_map": {"paint": "blue"},
       "pose": {"x": -1, "y": 0, "yaw_deg": 90}},
      {"name": "pole", "material": "grey",
       "primitives": [{"type": "cylinder", "centre": [0, 1, 1], "radius": 0.1, "height": 2}]}
    ],
    "routes": {"reference": [[0, 0, 0], [0.5, 0, 90]], "patrol": [[0, -1, 180]]},
    "variants": {
      "changed": {
        "lighting": {"gain": 0.7, "tint": [1.1, 1.0, 0.8]},
        "edits": [
          {"op": "swap", "objects": ["crate_red", "crate_blue"], "change": "a"},
          {"op": "move", "object": "pole", "by": {"x": 0.5, "yaw_deg": 10}, "change": "B"},
          {"op": "add", "change": "b", "object": {"name": "stripe", "material": "red",
            "pose": {"x": 0, "y": -1},
            "primitives": [{"type": "box", "centre": [0, 0, 0.0015], "size": [0.1, 0.7, 0.003]}]}},
          {"op": "remove", "object": "crate_red", "change": "R"},
          {"op": "recolour", "object": "crate_blue", "material": "grey", "change": "C"}
        ]
      }
    }
  })");
}

std::string error_of(const json& doc) {
  try {
    parse_scene(doc, "test.json");
  } catch (const SceneError& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, ParsesObjectsTemplatesRoutesAndIds) {
  const Scene s = parse_scene(minimal(), "test.json");
  ASSERT_EQ(s.objects.size(), 4U);
  EXPECT_EQ(s.objects[1].category, "box");
  EXPECT_EQ(s.materials[static_cast<std::size_t>(s.objects[1].primitives[0].material)].name, "red");
  EXPECT_EQ(s.materials[static_cast<std::size_t>(s.objects[2].primitives[0].material)].name,
            "blue");
  EXPECT_NEAR(s.objects[2].pose.yaw, M_PI / 2, 1e-12);
  ASSERT_EQ(s.route("reference").size(), 2U);
  EXPECT_NEAR(s.route("reference")[1].yaw, M_PI / 2, 1e-12);
  // Ids: reference objects in file order, then objects added by variants.
  EXPECT_EQ(s.object_id("floor"), 0);
  EXPECT_EQ(s.object_id("pole"), 3);
  EXPECT_EQ(s.object_id("stripe"), 4);
  EXPECT_EQ(s.object_id("nothing"), -1);
  ASSERT_EQ(s.variants.size(), 2U);
  EXPECT_EQ(s.variants[0].name, "reference");
}

TEST(Scene, VariantAppliesEditsAndLighting) {
  const Scene s = parse_scene(minimal(), "test.json");
  const Variant& v = s.variant("changed");
  EXPECT_DOUBLE_EQ(v.lighting.gain, 0.7);
  EXPECT_DOUBLE_EQ(v.lighting.tint.z(), 0.8);
  EXPECT_DOUBLE_EQ(s.variant("reference").lighting.gain, 1.0);
  const auto objs = s.objects_of("changed");
  const auto find = [&](const std::string& n) -> const ObjectSpec* {
    for (const auto& o : objs) {
      if (o.name == n) return &o;
    }
    return nullptr;
  };
  EXPECT_EQ(find("crate_red"), nullptr);  // removed after the swap
  ASSERT_NE(find("crate_blue"), nullptr);
  EXPECT_DOUBLE_EQ(find("crate_blue")->pose.x, 1.0);  // swapped onto the red crate's place
  EXPECT_DOUBLE_EQ(find("crate_blue")->pose.yaw, 0.0);
  EXPECT_EQ(s.materials[static_cast<std::size_t>(find("crate_blue")->primitives[0].material)].name,
            "grey");
  EXPECT_DOUBLE_EQ(find("pole")->pose.x, 0.5);
  EXPECT_NEAR(find("pole")->pose.yaw, 10.0 * M_PI / 180.0, 1e-12);
  ASSERT_NE(find("stripe"), nullptr);
  // The reference is untouched.
  EXPECT_EQ(s.objects_of("reference").size(), 4U);
}

TEST(Scene, GroundTruthRegionsFromEdits) {
  const Scene s = parse_scene(minimal(), "test.json");
  const auto changes = ground_truth_changes(s, "changed");
  ASSERT_EQ(changes.size(), 5U);
  // Swap of equal crates: colour only, at both places.
  EXPECT_EQ(changes[0].id, "a");
  EXPECT_EQ(changes[0].kind, ChangeKind::swapped);
  ASSERT_EQ(changes[0].regions.size(), 2U);
  EXPECT_FALSE(changes[0].geometric);
  EXPECT_EQ(changes[0].regions[0].role, RegionRole::appearance);
  EXPECT_NEAR(changes[0].regions[0].box.centre.x(), 1.0, 1e-12);
  EXPECT_NEAR(changes[0].regions[1].box.centre.x(), -1.0, 1e-12);
  // The pole moved by 0.5 m and turned 10 deg about its object origin, 1 m from the pole.
  EXPECT_EQ(changes[1].kind, ChangeKind::moved);
  ASSERT_EQ(changes[1].regions.size(), 2U);
  EXPECT_TRUE(changes[1].geometric);
  const double a = 10.0 * M_PI / 180.0;
  EXPECT_NEAR((changes[1].regions[0].box.centre - Eigen::Vector3d(0, 1, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(
      (changes[1].regions[1].box.centre - Eigen::Vector3d(0.5 - std::sin(a), std::cos(a), 1))
          .norm(),
      0.0, 1e-12);
  EXPECT_NEAR(changes[1].regions[0].box.half_extents.z(), 1.0, 1e-12);
  // A 3 mm stripe is below the geometric limit: colour only.
  EXPECT_EQ(changes[2].kind, ChangeKind::added);
  ASSERT_EQ(changes[2].regions.size(), 1U);
  EXPECT_FALSE(changes[2].regions[0].geometric);
  EXPECT_FALSE(changes[2].before.has_value());
  EXPECT_EQ(changes[3].kind, ChangeKind::removed);
  EXPECT_EQ(changes[3].regions[0].role, RegionRole::old_place);
  EXPECT_EQ(changes[4].kind, ChangeKind::recoloured);
  EXPECT_EQ(changes[4].regions[0].role, RegionRole::appearance);
  EXPECT_TRUE(ground_truth_changes(s, "reference").empty());
}

TEST(Scene, DocumentedExampleParsesAndHasItsChanges) {
  // docs/scene-format.md ends with an example scene: it must stay valid.
  std::ifstream in(PATROL_SOURCE_DIR "/docs/scene-format.md");
  ASSERT_TRUE(in);
  const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto begin = doc.find("```json\n");
  ASSERT_NE(begin, std::string::npos);
  const auto end = doc.find("\n```", begin + 8);
  ASSERT_NE(end, std::string::npos);
  const Scene s = parse_scene(json::parse(doc.substr(begin + 8, end - begin - 8)), "example");
  EXPECT_EQ(s.objects.size(), 5U);
  EXPECT_EQ(s.objects[4].category, "chair");  // from the template
  EXPECT_EQ(s.materials[static_cast<std::size_t>(s.objects[4].primitives[1].material)].name,
            "blue");  // slot "fabric" mapped by material_map
  const auto changes = ground_truth_changes(s, "changed");
  ASSERT_EQ(changes.size(), 2U);
  EXPECT_EQ(changes[0].kind, ChangeKind::moved);
  EXPECT_TRUE(changes[0].geometric);
  ASSERT_TRUE(changes[0].before && changes[0].after);
  EXPECT_NEAR(changes[0].after->centre.x() - changes[0].before->centre.x(), -0.8, 1e-12);
  // A poster swapped for another: same geometry, appearance only.
  EXPECT_EQ(changes[1].kind, ChangeKind::retextured);
  EXPECT_FALSE(changes[1].geometric);
  ASSERT_EQ(changes[1].regions.size(), 1U);
  EXPECT_EQ(changes[1].regions[0].role, RegionRole::appearance);
  EXPECT_NEAR(changes[1].regions[0].box.centre.y(), 2.995, 1e-12);
}

TEST(Scene, ErrorsNameFilePathAndProblem) {
  json doc = minimal();
  doc["objects"][1]["pose"]["x"] = "one";
  EXPECT_EQ(error_of(doc), "test.json: /objects/1/pose/x: expected a number, got string");

  doc = minimal();
  doc["objects"][0]["primitives"][0]["size"] = json::array({1, 2, 3});
  EXPECT_EQ(error_of(doc),
            "test.json: /objects/0/primitives/0/size: expected an array of 2 numbers, got an "
            "array of 3");

  doc = minimal();
  doc["objects"][0]["primitives"][0]["colour"] = 1;
  EXPECT_NE(error_of(doc).find("/objects/0/primitives/0: unknown key \"colour\""),
            std::string::npos);

  doc = minimal();
  doc["objects"][3]["material"] = "gold";
  EXPECT_EQ(error_of(doc), "test.json: /objects/3/material: unknown material \"gold\"");

  doc = minimal();
  doc["variants"]["changed"]["edits"][3]["object"] = "crate_green";
  EXPECT_EQ(error_of(doc),
            "test.json: /variants/changed/edits/3/object: no object \"crate_green\" in variant "
            "\"changed\" at this edit");

  doc = minimal();  // recolouring an object an earlier edit removed
  doc["variants"]["changed"]["edits"][4]["object"] = "crate_red";
  EXPECT_NE(error_of(doc).find("/edits/4/object: no object \"crate_red\""), std::string::npos);

  doc = minimal();
  doc["objects"][2]["name"] = "floor";
  EXPECT_EQ(error_of(doc), "test.json: /objects/2/name: duplicate object name \"floor\"");

  doc = minimal();
  doc["materials"]["red"]["colour"] = json::array({300, 0, 0});
  EXPECT_EQ(error_of(doc), "test.json: /materials/red/colour/0: value 300 out of range [0, 255]");

  doc = minimal();
  doc["routes"].erase("patrol");
  EXPECT_EQ(error_of(doc), "test.json: /routes: missing required route \"patrol\"");

  doc = minimal();
  doc["objects"][3]["primitives"][0]["radius"] = -1;
  EXPECT_EQ(error_of(doc),
            "test.json: /objects/3/primitives/0/radius: expected a positive number, got "
            "-1.000000");

  doc = minimal();
  doc["variants"]["changed"]["edits"][1]["op"] = "teleport";
  EXPECT_NE(error_of(doc).find("/edits/1/op: unknown edit op \"teleport\""), std::string::npos);
}

TEST(Scene, LoadNamesMissingAndInvalidFiles) {
  try {
    load_scene("/nonexistent/lab.json");
    FAIL() << "no exception";
  } catch (const SceneError& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/lab.json: cannot open the scene file");
  }
  EXPECT_THROW(parse_scene(minimal(), "t").variant("night"), SceneError);
}

}  // namespace
}  // namespace patrol::sim
