#include "hardware/sim/scene.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <numbers>
#include <set>
#include <sstream>

namespace patrol::sim {

using nlohmann::json;

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

std::string type_name(const json& j) { return j.type_name(); }

/// A JSON value with its path (a JSON pointer) in the document, so every error can say
/// exactly where the problem is.
class Node {
 public:
  Node(const json& j, std::string path, const std::string& source)
      : j_(&j), path_(std::move(path)), source_(&source) {}

  [[noreturn]] void fail(const std::string& problem) const {
    throw SceneError(*source_ + ": " + (path_.empty() ? std::string("/") : path_) + ": " + problem);
  }

  const json& raw() const { return *j_; }
  const std::string& path() const { return path_; }

  bool is_object() const { return j_->is_object(); }
  bool is_string() const { return j_->is_string(); }
  bool is_array() const { return j_->is_array(); }

  void expect_object() const {
    if (!j_->is_object()) fail("expected an object, got " + type_name(*j_));
  }

  /// Rejects keys outside `allowed` (typos would otherwise be ignored silently); keys
  /// starting with '_' and "comment" are free for the author's notes.
  void allow_keys(std::initializer_list<std::string_view> allowed) const {
    expect_object();
    for (const auto& [key, value] : j_->items()) {
      if (key == "comment" || (!key.empty() && key[0] == '_')) continue;
      if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
        std::string list;
        for (const auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        std::string problem = "unknown key \"" + key + "\" (allowed: ";
        problem += list;
        problem += ")";
        fail(problem);
      }
    }
  }

  bool has(std::string_view key) const { return j_->is_object() && j_->contains(key); }

  Node at(std::string_view key) const {
    expect_object();
    const auto it = j_->find(key);
    if (it == j_->end()) fail("missing required key \"" + std::string(key) + "\"");
    return Node(*it, path_ + "/" + std::string(key), *source_);
  }

  std::optional<Node> get(std::string_view key) const {
    expect_object();
    const auto it = j_->find(key);
    if (it == j_->end()) return std::nullopt;
    return Node(*it, path_ + "/" + std::string(key), *source_);
  }

  std::size_t size() const {
    if (!j_->is_array()) fail("expected an array, got " + type_name(*j_));
    return j_->size();
  }

  Node operator[](std::size_t i) const {
    return Node(j_->at(i), path_ + "/" + std::to_string(i), *source_);
  }

  double number() const {
    if (!j_->is_number()) fail("expected a number, got " + type_name(*j_));
    const double v = j_->get<double>();
    if (!std::isfinite(v)) fail("expected a finite number");
    return v;
  }

  double number_in(double lo, double hi) const {
    const double v = number();
    if (v < lo || v > hi) {
      std::ostringstream s;
      s << "value " << v << " out of range [" << lo << ", " << hi << "]";
      fail(s.str());
    }
    return v;
  }

  double positive() const {
    const double v = number();
    if (v <= 0.0) fail("expected a positive number, got " + std::to_string(v));
    return v;
  }

  int integer_in(int lo, int hi) const {
    if (!j_->is_number_integer()) fail("expected an integer, got " + type_name(*j_));
    const auto v = j_->get<long long>();
    if (v < lo || v > hi) {
      fail("value " + std::to_string(v) + " out of range [" + std::to_string(lo) + ", " +
           std::to_string(hi) + "]");
    }
    return static_cast<int>(v);
  }

  std::string string() const {
    if (!j_->is_string()) fail("expected a string, got " + type_name(*j_));
    return j_->get<std::string>();
  }

  std::string nonempty_string() const {
    std::string s = string();
    if (s.empty()) fail("expected a non-empty string");
    return s;
  }

  bool boolean() const {
    if (!j_->is_boolean()) fail("expected true or false, got " + type_name(*j_));
    return j_->get<bool>();
  }

  std::vector<double> numbers(std::size_t n) const {
    if (!j_->is_array() || j_->size() != n) {
      fail("expected an array of " + std::to_string(n) + " numbers, got " +
           (j_->is_array() ? "an array of " + std::to_string(j_->size()) : type_name(*j_)));
    }
    std::vector<double> out;
    for (std::size_t i = 0; i < n; ++i) out.push_back((*this)[i].number());
    return out;
  }

  Eigen::Vector3d vec3() const {
    const auto v = numbers(3);
    return {v[0], v[1], v[2]};
  }

  Eigen::Vector3d unit_vec3() const {
    const Eigen::Vector3d v = vec3();
    if (v.norm() < 1e-9) fail("expected a non-zero direction");
    return v.normalized();
  }

  /// An sRGB colour: [r, g, b] with integers 0..255.
  Rgb colour() const {
    if (!j_->is_array() || j_->size() != 3) fail("expected a colour [r, g, b] (0..255)");
    const auto c = [&](std::size_t i) {
      return static_cast<std::uint8_t>((*this)[i].integer_in(0, 255));
    };
    return Rgb{c(0), c(1), c(2)};
  }

  /// Linear RGB factors: a number (grey) or [r, g, b], each in [lo, hi].
  Eigen::Vector3d rgb_factor(double lo, double hi) const {
    if (j_->is_number()) return Eigen::Vector3d::Constant(number_in(lo, hi));
    Eigen::Vector3d v = vec3();  // checks the shape first
    for (std::size_t i = 0; i < 3; ++i) (*this)[i].number_in(lo, hi);
    return v;
  }

 private:
  const json* j_;
  std::string path_;
  const std::string* source_;
};

Eigen::Matrix3d yaw_matrix(double yaw) {
  return Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

/// Builds the scene while parsing: materials by name, templates, and the ids of objects.
class Parser {
 public:
  Parser(const json& doc, std::string source)
      : source_(std::move(source)), root_(doc, "", source_) {}

  Scene run() {
    root_.allow_keys({"format", "version", "name", "description", "materials", "templates",
                      "objects", "lighting", "routes", "variants"});
    if (root_.at("format").string() != "patrol-scene") {
      root_.at("format").fail("expected \"patrol-scene\"");
    }
    if (root_.at("version").integer_in(1, 1000) != 1) {
      root_.at("version").fail("unsupported version (this build reads version 1)");
    }
    scene_.source = source_;
    scene_.name = root_.at("name").nonempty_string();

    if (const auto mats = root_.get("materials")) {
      mats->expect_object();
      for (const auto& [key, value] : mats->raw().items()) {
        material_nodes_.emplace(key, Node(value, mats->path() + "/" + key, source_));
      }
    }
    if (const auto tpl = root_.get("templates")) {
      tpl->expect_object();
      for (const auto& [key, value] : tpl->raw().items()) {
        template_nodes_.emplace(key, Node(value, tpl->path() + "/" + key, source_));
      }
    }

    const Node objects = root_.at("objects");
    std::set<std::string> names;
    for (std::size_t i = 0; i < objects.size(); ++i) {
      ObjectSpec obj = parse_object(objects[i]);
      if (!names.insert(obj.name).second) {
        objects[i].at("name").fail("duplicate object name \"" + obj.name + "\"");
      }
      scene_.object_names.push_back(obj.name);
      scene_.objects.push_back(std::move(obj));
    }

    if (const auto lighting = root_.get("lighting")) {
      scene_.lighting = parse_lighting(*lighting, Lighting{});
    }

    const Node routes = root_.at("routes");
    routes.expect_object();
    for (const auto& [key, value] : routes.raw().items()) {
      const Node route(value, routes.path() + "/" + key, source_);
      std::vector<RoutePose> poses;
      for (std::size_t i = 0; i < route.size(); ++i) {
        const auto v = route[i].numbers(3);
        poses.push_back(RoutePose{v[0], v[1], v[2] * kDegToRad});
      }
      if (poses.empty()) route.fail("a route needs at least one pose");
      scene_.routes.emplace(key, std::move(poses));
    }
    for (const char* required : {"reference", "patrol"}) {
      if (!scene_.routes.contains(required)) {
        routes.fail(std::string("missing required route \"") + required + "\"");
      }
    }

    scene_.variants.push_back(Variant{"reference", "the reference world", scene_.lighting, {}});
    if (const auto variants = root_.get("variants")) {
      variants->expect_object();
      for (const auto& [key, value] : variants->raw().items()) {
        const Node v(value, variants->path() + "/" + key, source_);
        if (key == "reference") v.fail("\"reference\" is implicit (the objects as listed)");
        scene_.variants.push_back(parse_variant(key, v, names));
      }
    }
    return std::move(scene_);
  }

 private:
  int material_index(const Node& ref, const std::map<std::string, std::string>& map) {
    if (ref.is_object()) {
      scene_.materials.push_back(parse_material(ref, ref.path()));
      return static_cast<int>(scene_.materials.size()) - 1;
    }
    std::string name = ref.nonempty_string();
    if (const auto it = map.find(name); it != map.end()) name = it->second;
    if (const auto it = material_index_.find(name); it != material_index_.end()) {
      return it->second;
    }
    const auto node = material_nodes_.find(name);
    if (node == material_nodes_.end()) ref.fail("unknown material \"" + name + "\"");
    scene_.materials.push_back(parse_material(node->second, name));
    const int index = static_cast<int>(scene_.materials.size()) - 1;
    material_index_.emplace(name, index);
    return index;
  }

  MaterialSpec parse_material(const Node& m, const std::string& name) {
    MaterialSpec spec;
    spec.name = name;
    const std::string type = m.at("type").string();
    const auto opt_number = [&](std::string_view key, double& out, double lo, double hi) {
      if (const auto n = m.get(key)) out = n->number_in(lo, hi);
    };
    const auto colour = [&](std::string_view key, Rgb fallback) {
      const auto n = m.get(key);
      return n ? n->colour() : fallback;
    };
    const auto common_tiled = [&] {
      opt_number("period_m", spec.period_m, 0.05, 20.0);
      opt_number("texels_per_m", spec.texels_per_m, 10.0, 2000.0);
      opt_number("speckles_per_m2", spec.speckles_per_m2, 0.0, 10000.0);
      opt_number("speckle_m", spec.speckle_m, 0.0, 0.5);
      opt_number("speckle_contrast", spec.speckle_contrast, 0.0, 0.75);
      if (const auto s = m.get("seed"))
        spec.seed = static_cast<std::uint64_t>(s->integer_in(0, 1 << 30));
      if (spec.period_m * spec.texels_per_m > 4096.0) {
        m.fail("texture sheet too large: period_m * texels_per_m must be <= 4096 texels");
      }
    };
    if (type == "solid") {
      m.allow_keys({"type", "colour"});
      spec.kind = TextureKind::solid;
      spec.colours = {m.at("colour").colour()};
    } else if (type == "noise") {
      m.allow_keys({"type", "colour", "accent", "feature_m", "contrast", "period_m", "texels_per_m",
                    "speckles_per_m2", "speckle_m", "speckle_contrast", "seed"});
      spec.kind = TextureKind::noise;
      spec.colours = {m.at("colour").colour()};
      if (m.has("accent")) spec.colours.push_back(m.at("accent").colour());
      opt_number("feature_m", spec.feature_m, 0.002, 10.0);
      opt_number("contrast", spec.contrast, 0.0, 2.0);
      common_tiled();
    } else if (type == "checker") {
      m.allow_keys({"type", "colour", "colour2", "feature_m", "period_m", "texels_per_m",
                    "speckles_per_m2", "speckle_m", "speckle_contrast", "seed"});
      spec.kind = TextureKind::checker;
      spec.colours = {colour("colour", Rgb{30, 30, 30}), colour("colour2", Rgb{220, 220, 220})};
      opt_number("feature_m", spec.feature_m, 0.002, 10.0);
      common_tiled();
    } else if (type == "tiles") {
      m.allow_keys({"type", "colour", "grout", "feature_m", "line_m", "contrast", "period_m",
                    "texels_per_m", "speckles_per_m2", "speckle_m", "speckle_contrast", "seed"});
      spec.kind = TextureKind::tiles;
      spec.colours = {m.at("colour").colour(), colour("grout", Rgb{90, 90, 90})};
      spec.feature_m = 0.3;
      spec.contrast = 0.1;
      opt_number("feature_m", spec.feature_m, 0.01, 10.0);
      opt_number("line_m", spec.line_m, 0.0, 0.5);
      opt_number("contrast", spec.contrast, 0.0, 2.0);
      common_tiled();
    } else if (type == "wood") {
      m.allow_keys({"type", "colour", "dark", "feature_m", "contrast", "period_m", "texels_per_m",
                    "speckles_per_m2", "speckle_m", "speckle_contrast", "seed"});
      spec.kind = TextureKind::wood;
      spec.colours = {m.at("colour").colour(), colour("dark", Rgb{120, 80, 50})};
      spec.feature_m = 0.012;
      opt_number("feature_m", spec.feature_m, 0.001, 1.0);
      opt_number("contrast", spec.contrast, 0.0, 2.0);
      common_tiled();
    } else if (type == "poster") {
      m.allow_keys(
          {"type", "background", "palette", "text", "shapes", "width_px", "height_px", "seed"});
      spec.kind = TextureKind::poster;
      spec.colours = {colour("background", Rgb{235, 235, 230})};
      if (const auto p = m.get("palette")) {
        for (std::size_t i = 0; i < p->size(); ++i) spec.colours.push_back((*p)[i].colour());
      }
      if (const auto t = m.get("text")) {
        for (std::size_t i = 0; i < t->size(); ++i) spec.text.push_back((*t)[i].string());
      }
      if (const auto s = m.get("shapes")) spec.shapes = s->integer_in(0, 1000);
      if (const auto w = m.get("width_px")) spec.width_px = w->integer_in(16, 4096);
      if (const auto h = m.get("height_px")) spec.height_px = h->integer_in(16, 4096);
      if (const auto s = m.get("seed"))
        spec.seed = static_cast<std::uint64_t>(s->integer_in(0, 1 << 30));
    } else {
      m.at("type").fail("unknown material type \"" + type +
                        "\" (solid, noise, checker, tiles, wood, poster)");
    }
    return spec;
  }

  static Eigen::Matrix3d rotation_of(const Node& p) {
    if (p.has("yaw_deg") && p.has("rpy_deg")) p.fail("give either yaw_deg or rpy_deg, not both");
    if (const auto y = p.get("yaw_deg")) return yaw_matrix(y->number() * kDegToRad);
    if (const auto r = p.get("rpy_deg")) {
      const Eigen::Vector3d rpy = r->vec3() * kDegToRad;
      return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
              Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
    }
    return Eigen::Matrix3d::Identity();
  }

  PrimitiveSpec parse_primitive(const Node& p, int default_material, bool default_window,
                                const std::map<std::string, std::string>& map) {
    PrimitiveSpec prim;
    const std::string type = p.at("type").string();
    if (type == "box") {
      p.allow_keys({"type", "part", "centre", "size", "yaw_deg", "rpy_deg", "material", "window"});
      prim.shape = Shape::box;
      const Eigen::Vector3d size = p.at("size").vec3();
      if ((size.array() <= 0.0).any()) p.at("size").fail("box sizes must be positive");
      prim.half = 0.5 * size;
      prim.rotation = rotation_of(p);
    } else if (type == "quad") {
      p.allow_keys({"type", "part", "centre", "size", "normal", "up", "material", "window"});
      prim.shape = Shape::quad;
      const auto size = p.at("size").numbers(2);
      if (size[0] <= 0.0 || size[1] <= 0.0) p.at("size").fail("quad sizes must be positive");
      prim.half = {0.5 * size[0], 0.5 * size[1], 0.0};
      const Eigen::Vector3d normal = p.at("normal").unit_vec3();
      Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
      if (const auto u = p.get("up")) {
        up = u->unit_vec3();
      } else if (std::abs(normal.z()) > 0.9) {
        up = Eigen::Vector3d::UnitY();  // a floor or ceiling quad: v along +y by default
      }
      // Local x = right, y = up (as seen from the normal side), z = normal.
      const Eigen::Vector3d right = up.cross(normal);
      if (right.norm() < 1e-6) p.at("up").fail("\"up\" must not be parallel to \"normal\"");
      prim.rotation.col(0) = right.normalized();
      prim.rotation.col(2) = normal;
      prim.rotation.col(1) = normal.cross(prim.rotation.col(0));
    } else if (type == "cylinder") {
      p.allow_keys({"type", "part", "centre", "radius", "height", "axis", "material", "window"});
      prim.shape = Shape::cylinder;
      const double r = p.at("radius").positive();
      prim.half = {r, r, 0.5 * p.at("height").positive()};
      if (const auto a = p.get("axis")) {
        const Eigen::Vector3d axis = a->unit_vec3();
        prim.rotation =
            Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
      }
    } else {
      p.at("type").fail("unknown primitive type \"" + type + "\" (box, quad, cylinder)");
    }
    prim.centre = p.at("centre").vec3();
    if (const auto part = p.get("part")) prim.part = part->string();
    prim.material = default_material;
    if (const auto m = p.get("material")) prim.material = material_index(*m, map);
    if (prim.material < 0) p.fail("no material: give one here or on the object");
    prim.window = default_window;
    if (const auto w = p.get("window")) prim.window = w->boolean();
    return prim;
  }

  static ObjectPose parse_pose(const Node& n, ObjectPose pose) {
    n.allow_keys({"x", "y", "z", "yaw_deg"});
    if (const auto v = n.get("x")) pose.x = v->number();
    if (const auto v = n.get("y")) pose.y = v->number();
    if (const auto v = n.get("z")) pose.z = v->number();
    if (const auto v = n.get("yaw_deg")) pose.yaw = v->number() * kDegToRad;
    return pose;
  }

  ObjectSpec parse_object(const Node& o) {
    o.allow_keys({"name", "category", "pose", "material", "window", "primitives", "template",
                  "material_map"});
    ObjectSpec obj;
    obj.name = o.at("name").nonempty_string();
    if (const auto c = o.get("category")) obj.category = c->string();
    if (const auto p = o.get("pose")) obj.pose = parse_pose(*p, ObjectPose{});

    std::map<std::string, std::string> map;
    if (const auto mm = o.get("material_map")) {
      mm->expect_object();
      for (const auto& [slot, target] : mm->raw().items()) {
        map.emplace(slot, Node(target, mm->path() + "/" + slot, source_).nonempty_string());
      }
    }
    int default_material = -1;
    if (const auto m = o.get("material")) default_material = material_index(*m, map);
    bool window = false;
    if (const auto w = o.get("window")) window = w->boolean();

    if (o.has("primitives") == o.has("template")) {
      o.fail("give exactly one of \"primitives\" or \"template\"");
    }
    std::optional<Node> prims = o.get("primitives");
    if (const auto t = o.get("template")) {
      const std::string name = t->nonempty_string();
      const auto it = template_nodes_.find(name);
      if (it == template_nodes_.end()) t->fail("unknown template \"" + name + "\"");
      const Node& tpl = it->second;
      tpl.allow_keys({"category", "material", "primitives"});
      if (obj.category.empty() && tpl.has("category")) obj.category = tpl.at("category").string();
      if (default_material < 0 && tpl.has("material")) {
        default_material = material_index(tpl.at("material"), map);
      }
      prims = tpl.at("primitives");
    }
    for (std::size_t i = 0; i < prims->size(); ++i) {
      obj.primitives.push_back(parse_primitive((*prims)[i], default_material, window, map));
    }
    if (obj.primitives.empty()) prims->fail("an object needs at least one primitive");
    return obj;
  }

  Light parse_light(const Node& n) {
    n.allow_keys({"type", "position", "direction", "colour", "intensity", "falloff_m", "shadows"});
    Light light;
    const std::string type = n.at("type").string();
    if (type == "point") {
      light.type = Light::Type::point;
      light.position = n.at("position").vec3();
      if (n.has("direction")) n.at("direction").fail("a point light has no direction");
    } else if (type == "directional") {
      light.type = Light::Type::directional;
      light.direction = n.at("direction").unit_vec3();
      if (n.has("position")) n.at("position").fail("a directional light has no position");
    } else {
      n.at("type").fail("unknown light type \"" + type + "\" (point, directional)");
    }
    if (const auto c = n.get("colour")) light.colour = c->rgb_factor(0.0, 10.0);
    if (const auto i = n.get("intensity")) light.intensity = i->number_in(0.0, 1000.0);
    if (const auto f = n.get("falloff_m")) light.falloff_m = f->positive();
    if (const auto s = n.get("shadows")) light.shadows = s->boolean();
    return light;
  }

  Lighting parse_lighting(const Node& n, Lighting base) {
    n.allow_keys({"ambient", "gain", "tint", "lights"});
    if (const auto a = n.get("ambient")) base.ambient = a->rgb_factor(0.0, 10.0);
    if (const auto g = n.get("gain")) base.gain = g->number_in(0.0, 100.0);
    if (const auto t = n.get("tint")) base.tint = t->rgb_factor(0.0, 10.0);
    if (const auto l = n.get("lights")) {
      base.lights.clear();
      for (std::size_t i = 0; i < l->size(); ++i) base.lights.push_back(parse_light((*l)[i]));
    }
    return base;
  }

  Variant parse_variant(const std::string& name, const Node& v,
                        const std::set<std::string>& reference_names) {
    v.allow_keys({"description", "lighting", "edits"});
    Variant variant;
    variant.name = name;
    if (const auto d = v.get("description")) variant.description = d->string();
    variant.lighting = scene_.lighting;
    if (const auto l = v.get("lighting")) variant.lighting = parse_lighting(*l, scene_.lighting);
    // The objects present while the edits apply in order, so that an edit cannot refer
    // to an object removed (or not yet added) by an earlier one.
    std::set<std::string> present = reference_names;
    const auto existing = [&](const Node& n) {
      std::string obj = n.nonempty_string();
      if (!present.contains(obj)) {
        n.fail("no object \"" + obj + "\" in variant \"" + name + "\" at this edit");
      }
      return obj;
    };
    std::map<std::string, ObjectPose> poses;
    for (const auto& o : scene_.objects) poses.emplace(o.name, o.pose);

    if (const auto edits = v.get("edits")) {
      for (std::size_t i = 0; i < edits->size(); ++i) {
        const Node e = (*edits)[i];
        Edit edit;
        const std::string op = e.at("op").string();
        if (op == "move") {
          e.allow_keys({"op", "object", "to", "by", "change", "description", "geometric"});
          edit.op = Edit::Op::move;
          edit.object = existing(e.at("object"));
          if (e.has("to") == e.has("by")) e.fail("a move needs exactly one of \"to\" or \"by\"");
          ObjectPose pose = poses.at(edit.object);
          if (const auto to = e.get("to")) {
            pose = parse_pose(*to, pose);
          } else {
            const ObjectPose d = parse_pose(e.at("by"), ObjectPose{});
            pose.x += d.x;
            pose.y += d.y;
            pose.z += d.z;
            pose.yaw += d.yaw;
          }
          edit.pose = pose;
          poses[edit.object] = pose;
        } else if (op == "remove") {
          e.allow_keys({"op", "object", "change", "description", "geometric"});
          edit.op = Edit::Op::remove;
          edit.object = existing(e.at("object"));
          present.erase(edit.object);
        } else if (op == "add") {
          e.allow_keys({"op", "object", "change", "description", "geometric"});
          edit.op = Edit::Op::add;
          edit.added = parse_object(e.at("object"));
          edit.object = edit.added.name;
          if (present.contains(edit.object)) {
            e.at("object").at("name").fail("object \"" + edit.object + "\" already exists");
          }
          present.insert(edit.object);
          poses[edit.object] = edit.added.pose;
          if (scene_.object_id(edit.object) < 0) scene_.object_names.push_back(edit.object);
        } else if (op == "recolour" || op == "retexture") {
          e.allow_keys({"op", "object", "material", "parts", "change", "description", "geometric"});
          edit.op = op == "recolour" ? Edit::Op::recolour : Edit::Op::retexture;
          edit.object = existing(e.at("object"));
          edit.material = material_index(e.at("material"), {});
          if (const auto parts = e.get("parts")) {
            for (std::size_t k = 0; k < parts->size(); ++k) {
              edit.parts.push_back((*parts)[k].nonempty_string());
            }
          }
          if (!edit.parts.empty()) {
            const ObjectSpec* obj = find_object(variant, edit.object);
            for (std::size_t k = 0; k < edit.parts.size(); ++k) {
              const bool found =
                  obj != nullptr &&
                  std::any_of(obj->primitives.begin(), obj->primitives.end(),
                              [&](const PrimitiveSpec& p) { return p.part == edit.parts[k]; });
              if (!found) (*e.get("parts"))[k].fail("no part \"" + edit.parts[k] + "\"");
            }
          }
        } else if (op == "swap") {
          e.allow_keys({"op", "objects", "change", "description", "geometric"});
          edit.op = Edit::Op::swap;
          const Node objs = e.at("objects");
          if (objs.size() != 2) objs.fail("a swap needs exactly two objects");
          edit.object = existing(objs[0]);
          edit.other = existing(objs[1]);
          if (edit.object == edit.other) objs.fail("cannot swap an object with itself");
          std::swap(poses[edit.object], poses[edit.other]);
        } else {
          e.at("op").fail("unknown edit op \"" + op +
                          "\" (move, remove, add, recolour, retexture, swap)");
        }
        edit.change = edit.object;
        if (const auto c = e.get("change")) edit.change = c->nonempty_string();
        if (const auto d = e.get("description")) edit.description = d->string();
        if (const auto g = e.get("geometric")) edit.geometric = g->boolean();
        variant.edits.push_back(std::move(edit));
      }
    }
    return variant;
  }

  /// The object called `object`: a reference object or one added by an earlier edit.
  const ObjectSpec* find_object(const Variant& variant, const std::string& object) const {
    for (const auto& o : scene_.objects) {
      if (o.name == object) return &o;
    }
    for (const auto& e : variant.edits) {
      if (e.op == Edit::Op::add && e.added.name == object) return &e.added;
    }
    return nullptr;
  }

  std::string source_;
  Node root_;
  Scene scene_;
  std::map<std::string, Node> material_nodes_;
  std::map<std::string, int> material_index_;
  std::map<std::string, Node> template_nodes_;
};

}  // namespace

Eigen::Isometry3d ObjectPose::transform() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = yaw_matrix(yaw);
  T.translation() = Eigen::Vector3d(x, y, z);
  return T;
}

OrientedBox ObjectSpec::local_bounds() const {
  Aabb box;
  for (const auto& p : primitives) {
    Eigen::Vector3d h = p.half;
    if (p.shape == Shape::quad) h.z() = 0.0;
    box.extend(OrientedBox{p.centre, p.rotation, h}.bounds());
  }
  return OrientedBox{box.centre(), Eigen::Matrix3d::Identity(), 0.5 * (box.max - box.min)};
}

OrientedBox ObjectSpec::world_bounds() const {
  const OrientedBox local = local_bounds();
  const Eigen::Isometry3d T = pose.transform();
  return OrientedBox{T * local.centre, T.linear() * local.rotation, local.half_extents};
}

const Variant* Scene::find_variant(std::string_view variant_name) const {
  for (const auto& v : variants) {
    if (v.name == variant_name) return &v;
  }
  return nullptr;
}

const Variant& Scene::variant(std::string_view variant_name) const {
  if (const Variant* v = find_variant(variant_name)) return *v;
  std::string list;
  for (const auto& v : variants) list += (list.empty() ? "" : ", ") + v.name;
  throw SceneError(source + ": no variant \"" + std::string(variant_name) + "\" (have: " + list +
                   ")");
}

const std::vector<RoutePose>& Scene::route(std::string_view route_name) const {
  const auto it = routes.find(route_name);
  if (it == routes.end()) {
    throw SceneError(source + ": no route \"" + std::string(route_name) + "\"");
  }
  return it->second;
}

int Scene::object_id(std::string_view object_name) const {
  const auto it = std::find(object_names.begin(), object_names.end(), object_name);
  return it == object_names.end() ? -1 : static_cast<int>(it - object_names.begin());
}

std::vector<ObjectSpec> Scene::objects_of(std::string_view variant_name) const {
  const Variant& v = variant(variant_name);
  std::vector<ObjectSpec> objs = objects;
  const auto find = [&](const std::string& object_name) {
    const auto it = std::find_if(objs.begin(), objs.end(),
                                 [&](const ObjectSpec& o) { return o.name == object_name; });
    // The parser checked that every edit names an object present at that point.
    assert(it != objs.end());
    return it;
  };
  for (const Edit& e : v.edits) {
    switch (e.op) {
      case Edit::Op::move:
        find(e.object)->pose = e.pose;
        break;
      case Edit::Op::remove:
        objs.erase(find(e.object));
        break;
      case Edit::Op::add:
        objs.push_back(e.added);
        break;
      case Edit::Op::recolour:
      case Edit::Op::retexture:
        for (auto& p : find(e.object)->primitives) {
          if (e.parts.empty() ||
              std::find(e.parts.begin(), e.parts.end(), p.part) != e.parts.end()) {
            p.material = e.material;
          }
        }
        break;
      case Edit::Op::swap:
        std::swap(find(e.object)->pose, find(e.other)->pose);
        break;
    }
  }
  return objs;
}

Scene parse_scene(const json& doc, std::string_view source) {
  return Parser(doc, std::string(source)).run();
}

Scene load_scene(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw SceneError(file.string() + ": cannot open the scene file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw SceneError(file.string() + ": not valid JSON: " + e.what());
  }
  return parse_scene(doc, file.string());
}

}  // namespace patrol::sim
