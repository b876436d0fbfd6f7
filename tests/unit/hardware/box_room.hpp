#pragma once
// A closed box room for tests of the simulated devices and the acquisition: x in [-3, 3],
// y in [-2, 2], z in [0, 2.5], surfaces facing inward, lit by ambient light only (so an
// image shows the printed albedo up to sensor noise).

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "core/cloud/transform.hpp"

namespace patrol::test {

/// The room's scene document with `extra` objects added.
inline nlohmann::json box_room(const nlohmann::json& extra = nlohmann::json::array()) {
  nlohmann::json doc = nlohmann::json::parse(R"({
    "format": "patrol-scene", "version": 1, "name": "box",
    "materials": {
      "wall": {"type": "noise", "colour": [170, 160, 150], "feature_m": 0.2},
      "red": {"type": "solid", "colour": [200, 30, 30]},
      "blue": {"type": "solid", "colour": [30, 30, 200]},
      "glass": {"type": "solid", "colour": [180, 200, 220]},
      "poster": {"type": "poster", "background": [235, 230, 220],
                 "palette": [[200, 30, 30], [30, 120, 40], [20, 40, 160], [240, 200, 0]],
                 "text": ["PATROLD", "NO ENTRY"], "shapes": 10, "seed": 3}
    },
    "objects": [
      {"name": "floor", "material": "wall", "primitives": [{"type": "quad", "centre": [0, 0, 0], "size": [6, 4], "normal": [0, 0, 1]}]},
      {"name": "ceiling", "material": "wall", "primitives": [{"type": "quad", "centre": [0, 0, 2.5], "size": [6, 4], "normal": [0, 0, -1]}]},
      {"name": "wall_east", "material": "wall", "primitives": [{"type": "quad", "centre": [3, 0, 1.25], "size": [4, 2.5], "normal": [-1, 0, 0]}]},
      {"name": "wall_west", "material": "wall", "primitives": [{"type": "quad", "centre": [-3, 0, 1.25], "size": [4, 2.5], "normal": [1, 0, 0]}]},
      {"name": "wall_north", "material": "wall", "primitives": [{"type": "quad", "centre": [0, 2, 1.25], "size": [6, 2.5], "normal": [0, -1, 0]}]},
      {"name": "wall_south", "material": "wall", "primitives": [{"type": "quad", "centre": [0, -2, 1.25], "size": [6, 2.5], "normal": [0, 1, 0]}]}
    ],
    "lighting": {"ambient": 1.0, "lights": []},
    "routes": {"reference": [[0, 0, 0]], "patrol": [[0, 0, 0]]}
  })");
  for (const auto& o : extra) doc["objects"].push_back(o);
  return doc;
}

/// A plane n . p = offset in the world frame.
struct Plane {
  Eigen::Vector3d normal;  ///< unit
  double offset;           ///< metres
};

/// The room's six surfaces by object name.
inline const std::map<std::string, Plane>& box_room_planes() {
  static const std::map<std::string, Plane> planes = {
      {"floor", {{0, 0, 1}, 0.0}},      {"ceiling", {{0, 0, 1}, 2.5}},
      {"wall_east", {{1, 0, 0}, 3.0}},  {"wall_west", {{1, 0, 0}, -3.0}},
      {"wall_north", {{0, 1, 0}, 2.0}}, {"wall_south", {{0, 1, 0}, -2.0}}};
  return planes;
}

}  // namespace patrol::test
