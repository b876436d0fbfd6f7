#include "hardware/dataset/dataset.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <stdexcept>

#include "hardware/dataset/sweep_file.hpp"

namespace patrol {
namespace fs = std::filesystem;
using nlohmann::json;

DatasetError::DatasetError(fs::path file, std::string field, const std::string& problem)
    : std::runtime_error(file.string() + ": " + field + ": " + problem),
      file_(std::move(file)),
      field_(std::move(field)) {}

namespace {

constexpr const char* kFormatName = "patrold-dataset";

// ---- writing ---------------------------------------------------------------------------

json to_json(const Transform& T) {
  const Eigen::Quaterniond q(T.linear());
  const Eigen::Vector3d t = T.translation();
  return {{"translation_m", {t.x(), t.y(), t.z()}},
          {"rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
}

json to_json(const PinholeCamera& c) {
  return {{"width", c.width}, {"height", c.height}, {"fx", c.fx},
          {"fy", c.fy},       {"cx", c.cx},         {"cy", c.cy}};
}

json to_json(const PanTiltSample& s) {
  return {{"stamp_s", s.stamp_s}, {"pan_deg", s.pan_deg}, {"tilt_deg", s.tilt_deg}};
}

json to_json(const Calibration& c) {
  return {{"T_robot_pantilt", to_json(c.T_robot_pantilt)},
          {"T_pantilt_laser", to_json(c.T_pantilt_laser)},
          {"T_pantilt_camera", to_json(c.T_pantilt_camera)},
          {"camera", to_json(c.camera)}};
}

/// Writes `text` to `path` through a temporary file, so a reader never sees half a file.
void write_text_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    if (!out) throw DatasetError(tmp, "(file)", "cannot write");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw DatasetError(path, "(file)", "cannot write: " + ec.message());
}

void write_bytes(const fs::path& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  if (!out) throw DatasetError(path, "(file)", "cannot write");
}

void write_png(const fs::path& path, const cv::Mat& image) {
  // Level 1: images with sensor noise barely compress further, and recording is faster.
  if (!cv::imwrite(path.string(), image, {cv::IMWRITE_PNG_COMPRESSION, 1})) {
    throw DatasetError(path, "(file)", "cannot write PNG");
  }
}

// ---- reading ---------------------------------------------------------------------------

/// A JSON value with where it came from, so every error names file and field.
class Field {
 public:
  Field(const json& j, const fs::path& file, std::string path)
      : j_(j), file_(file), path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& problem) const {
    throw DatasetError(file_, path_.empty() ? "(top level)" : path_, problem);
  }
  bool has(const char* key) const { return j_.is_object() && j_.contains(key); }
  Field operator[](const char* key) const {
    if (!j_.is_object()) fail("must be an object");
    const std::string sub = path_.empty() ? key : path_ + "." + key;
    if (!j_.contains(key)) throw DatasetError(file_, sub, "missing");
    return Field(j_.at(key), file_, sub);
  }
  Field item(std::size_t i) const {
    return Field(j_.at(i), file_, path_ + "[" + std::to_string(i) + "]");
  }
  std::size_t array_size() const {
    if (!j_.is_array()) fail("must be an array");
    return j_.size();
  }
  double number() const {
    if (!j_.is_number()) fail("must be a number");
    const double v = j_.get<double>();
    if (!std::isfinite(v)) fail("must be finite");
    return v;
  }
  double positive() const {
    const double v = number();
    if (!(v > 0.0)) fail("must be positive");
    return v;
  }
  int integer() const {
    if (!j_.is_number_integer()) fail("must be an integer");
    return j_.get<int>();
  }
  std::string string() const {
    if (!j_.is_string()) fail("must be a string");
    return j_.get<std::string>();
  }
  /// A file name inside the scan directory: no path separators, so a dataset cannot make
  /// the reader open files elsewhere.
  std::string file_name() const {
    std::string s = string();
    if (s.empty() || s.find('/') != std::string::npos || s.find('\\') != std::string::npos ||
        s == "." || s == "..") {
      fail("must be a plain file name");
    }
    return s;
  }
  const fs::path& file() const { return file_; }
  const std::string& path() const { return path_; }

 private:
  const json& j_;
  const fs::path& file_;
  std::string path_;
};

Eigen::Vector3d vec3(const Field& f) {
  if (f.array_size() != 3) f.fail("must hold 3 numbers");
  return {f.item(0).number(), f.item(1).number(), f.item(2).number()};
}

Transform transform_from(const Field& f) {
  const Eigen::Vector3d t = vec3(f["translation_m"]);
  const Field q = f["rotation_xyzw"];
  if (q.array_size() != 4) q.fail("must hold 4 numbers");
  const Eigen::Quaterniond quat(q.item(3).number(), q.item(0).number(), q.item(1).number(),
                                q.item(2).number());
  // Written from a rotation matrix with 17 digits, so the norm is 1 to ~1e-15; a norm
  // off by more than 1e-6 is a typo or damage, not rounding.
  if (std::abs(quat.norm() - 1.0) > 1e-6) q.fail("is not a unit quaternion");
  Transform T = Transform::Identity();
  T.linear() = quat.normalized().toRotationMatrix();
  T.translation() = t;
  return T;
}

PinholeCamera camera_from(const Field& f) {
  PinholeCamera c;
  c.width = f["width"].integer();
  c.height = f["height"].integer();
  if (c.width <= 0) f["width"].fail("must be positive");
  if (c.height <= 0) f["height"].fail("must be positive");
  c.fx = f["fx"].positive();
  c.fy = f["fy"].positive();
  c.cx = f["cx"].number();
  c.cy = f["cy"].number();
  return c;
}

PanTiltSample pantilt_from(const Field& f) {
  return {f["stamp_s"].number(), f["pan_deg"].number(), f["tilt_deg"].number()};
}

Calibration calibration_from(const Field& f) {
  Calibration c;
  c.T_robot_pantilt = transform_from(f["T_robot_pantilt"]);
  c.T_pantilt_laser = transform_from(f["T_pantilt_laser"]);
  c.T_pantilt_camera = transform_from(f["T_pantilt_camera"]);
  c.camera = camera_from(f["camera"]);
  return c;
}

json parse_json_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path, "(file)", "cannot open");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    throw DatasetError(path, "(file)", std::string("not valid JSON: ") + e.what());
  }
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path, "(file)", "cannot open");
  in.seekg(0, std::ios::end);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(in.tellg()));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!in) throw DatasetError(path, "(file)", "cannot read");
  return bytes;
}

cv::Mat read_image(const fs::path& path, int flags, int type, const char* what, int width,
                   int height) {
  if (!fs::exists(path)) throw DatasetError(path, "(file)", "missing");
  cv::Mat m = cv::imread(path.string(), flags);
  if (m.empty()) throw DatasetError(path, "(file)", std::string("not a readable ") + what);
  if (m.type() != type) throw DatasetError(path, "(pixels)", std::string("must be ") + what);
  if (m.cols != width || m.rows != height) {
    throw DatasetError(path, "(size)",
                       std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                           " pixels, expected " + std::to_string(width) + "x" +
                           std::to_string(height));
  }
  return m;
}

/// Refuses (std::invalid_argument) a scan the reader would reject, so a recording never
/// writes a dataset it cannot read back.
void check_writable(const RawScan& raw, const std::string& id, const PinholeCamera& cam) {
  const auto fail = [&](const std::string& field, const std::string& problem) {
    throw std::invalid_argument("dataset scan " + id + ": " + field + ": " + problem);
  };
  if (id.find('/') != std::string::npos || id == "." || id == "..")
    fail("id", "must be a plain directory name");
  for (std::size_t i = 0; i < raw.sweeps.size(); ++i) {
    for (std::size_t l = 0; l < raw.sweeps[i].lines.size(); ++l) {
      if (!raw.sweeps[i].lines[l].valid())
        fail("sweeps[" + std::to_string(i) + "].lines[" + std::to_string(l) + "]", "inconsistent");
    }
  }
  for (std::size_t i = 0; i < raw.images.size(); ++i) {
    const cv::Mat& m = raw.images[i].bgr;
    if (m.type() != CV_8UC3 || m.cols != cam.width || m.rows != cam.height) {
      fail("images[" + std::to_string(i) + "]", "must be 8-bit colour of the calibration's size " +
                                                    std::to_string(cam.width) + "x" +
                                                    std::to_string(cam.height));
    }
  }
  if (raw.rgbd) {
    const RgbdFrame& f = *raw.rgbd;
    const cv::Size size(f.camera.width, f.camera.height);
    if (f.bgr.type() != CV_8UC3 || f.bgr.size() != size)
      fail("rgbd.bgr", "must be 8-bit colour of the frame camera's size");
    if (f.depth.type() != CV_16UC1 || f.depth.size() != size)
      fail("rgbd.depth", "must be 16-bit single channel of the frame camera's size");
  }
}

}  // namespace

// ---- DatasetWriter ---------------------------------------------------------------------

DatasetWriter::DatasetWriter(fs::path dir, DatasetInfo info)
    : dir_(std::move(dir)), info_(std::move(info)) {
  if (fs::exists(dir_ / "dataset.json")) {
    throw DatasetError(dir_ / "dataset.json", "(file)", "a dataset exists here already");
  }
  std::error_code ec;
  fs::create_directories(dir_ / "scans", ec);
  if (ec) throw DatasetError(dir_, "(directory)", "cannot create: " + ec.message());
  write_index();
}

void DatasetWriter::write_index() const {
  json objects = json::array();
  for (const auto& [id, name] : info_.object_names) objects.push_back({{"id", id}, {"name", name}});
  json j = {{"format", kFormatName},
            {"version", kDatasetVersion},
            {"source", info_.source},
            {"calibration", to_json(info_.calibration)},
            {"ground_truth", {{"objects", objects}}},
            {"scans", scan_ids_}};
  write_text_atomically(dir_ / "dataset.json", j.dump(1) + "\n");
}

void DatasetWriter::add(const RawScan& raw) {
  std::string id = raw.id;
  if (id.empty()) {
    std::ostringstream s;
    s << std::setw(6) << std::setfill('0') << scan_ids_.size();
    id = s.str();
  }
  check_writable(raw, id, info_.calibration.camera);
  const fs::path scan_dir = dir_ / "scans" / id;
  std::error_code ec;
  fs::create_directories(scan_dir, ec);
  if (ec) throw DatasetError(scan_dir, "(directory)", "cannot create: " + ec.message());

  json j = {{"id", id},
            {"kind", raw.rgbd ? "rgbd" : "laser"},
            {"stamp_s", raw.stamp_s},
            {"odometry", to_json(raw.T_odom_robot)}};
  if (raw.T_world_robot_true) j["true_pose"] = to_json(*raw.T_world_robot_true);
  json sweeps = json::array();
  for (std::size_t i = 0; i < raw.sweeps.size(); ++i) {
    const RawSweep& s = raw.sweeps[i];
    const std::string name = "sweep_" + std::to_string(i) + ".bin";
    write_bytes(scan_dir / name, encode_sweep(s));
    sweeps.push_back({{"file", name},
                      {"pan_deg", s.pan_deg},
                      {"tilt_from_deg", s.tilt_from_deg},
                      {"tilt_to_deg", s.tilt_to_deg}});
  }
  j["sweeps"] = sweeps;
  json images = json::array();
  for (std::size_t i = 0; i < raw.images.size(); ++i) {
    const RawImage& im = raw.images[i];
    const std::string name = "image_" + std::to_string(i) + ".png";
    write_png(scan_dir / name, im.bgr);
    images.push_back({{"file", name}, {"stamp_s", im.stamp_s}, {"pantilt", to_json(im.pantilt)}});
  }
  j["images"] = images;
  if (raw.rgbd) {
    const RgbdFrame& f = *raw.rgbd;
    write_png(scan_dir / "colour.png", f.bgr);
    write_png(scan_dir / "depth.png", f.depth);
    j["rgbd"] = {{"colour", "colour.png"},
                 {"depth", "depth.png"},
                 {"depth_units_per_m", f.depth_units_per_m},
                 {"camera", to_json(f.camera)},
                 {"T_robot_camera", to_json(f.T_robot_camera)},
                 {"stamp_s", f.stamp_s}};
  }
  write_text_atomically(scan_dir / "scan.json", j.dump(1) + "\n");
  scan_ids_.push_back(id);
  write_index();
}

// ---- DatasetReader ---------------------------------------------------------------------

DatasetReader::DatasetReader(fs::path dir) : dir_(std::move(dir)) {
  const fs::path file = dir_ / "dataset.json";
  const json j = parse_json_file(file);
  const Field root(j, file, "");
  if (root["format"].string() != kFormatName) {
    root["format"].fail(std::string("must be \"") + kFormatName + "\"");
  }
  info_.version = root["version"].integer();
  if (info_.version != kDatasetVersion) {
    root["version"].fail("unsupported version " + std::to_string(info_.version) +
                         " (this build reads " + std::to_string(kDatasetVersion) + ")");
  }
  info_.source = root["source"].string();
  info_.calibration = calibration_from(root["calibration"]);
  if (root.has("ground_truth")) {
    const Field objects = root["ground_truth"]["objects"];
    for (std::size_t i = 0; i < objects.array_size(); ++i) {
      info_.object_names[objects.item(i)["id"].integer()] = objects.item(i)["name"].string();
    }
  }
  const Field scans = root["scans"];
  for (std::size_t i = 0; i < scans.array_size(); ++i) {
    const std::string id = scans.item(i).file_name();
    if (!fs::is_directory(dir_ / "scans" / id)) scans.item(i).fail("no directory scans/" + id);
    scan_ids_.push_back(id);
  }
}

RawScan DatasetReader::read(std::size_t k) const {
  if (k >= scan_ids_.size()) {
    throw DatasetError(
        dir_ / "dataset.json", "scans",
        "has " + std::to_string(scan_ids_.size()) + " scans, no scan " + std::to_string(k));
  }
  const fs::path scan_dir = dir_ / "scans" / scan_ids_[k];
  const fs::path file = scan_dir / "scan.json";
  const json j = parse_json_file(file);
  const Field root(j, file, "");
  RawScan raw;
  raw.id = root["id"].string();
  if (raw.id != scan_ids_[k]) root["id"].fail("\"" + raw.id + "\" differs from its directory");
  const std::string kind = root["kind"].string();
  if (kind != "laser" && kind != "rgbd") root["kind"].fail("must be \"laser\" or \"rgbd\"");
  raw.stamp_s = root["stamp_s"].number();
  raw.T_odom_robot = transform_from(root["odometry"]);
  if (root.has("true_pose")) raw.T_world_robot_true = transform_from(root["true_pose"]);

  const PinholeCamera& cam = info_.calibration.camera;
  const Field sweeps = root["sweeps"];
  for (std::size_t i = 0; i < sweeps.array_size(); ++i) {
    const Field s = sweeps.item(i);
    RawSweep sweep;
    sweep.pan_deg = s["pan_deg"].number();
    sweep.tilt_from_deg = s["tilt_from_deg"].number();
    sweep.tilt_to_deg = s["tilt_to_deg"].number();
    const fs::path bin = scan_dir / s["file"].file_name();
    if (!fs::exists(bin))
      throw DatasetError(bin, "(file)", "missing (listed in " + file.string() + ")");
    decode_sweep(read_bytes(bin), bin, sweep);
    raw.sweeps.push_back(std::move(sweep));
  }
  const Field images = root["images"];
  for (std::size_t i = 0; i < images.array_size(); ++i) {
    const Field im = images.item(i);
    RawImage image;
    image.stamp_s = im["stamp_s"].number();
    image.pantilt = pantilt_from(im["pantilt"]);
    image.bgr = read_image(scan_dir / im["file"].file_name(), cv::IMREAD_COLOR, CV_8UC3,
                           "8-bit colour image", cam.width, cam.height);
    raw.images.push_back(std::move(image));
  }
  if (kind == "laser" && raw.sweeps.empty()) sweeps.fail("a laser scan needs at least one sweep");
  if (kind == "rgbd") {
    const Field r = root["rgbd"];
    RgbdFrame f;
    f.camera = camera_from(r["camera"]);
    f.depth_units_per_m = r["depth_units_per_m"].positive();
    f.T_robot_camera = transform_from(r["T_robot_camera"]);
    f.stamp_s = r["stamp_s"].number();
    f.bgr = read_image(scan_dir / r["colour"].file_name(), cv::IMREAD_COLOR, CV_8UC3,
                       "8-bit colour image", f.camera.width, f.camera.height);
    f.depth = read_image(scan_dir / r["depth"].file_name(), cv::IMREAD_ANYDEPTH, CV_16UC1,
                         "16-bit depth image", f.camera.width, f.camera.height);
    raw.rgbd = std::move(f);
  }
  return raw;
}

// ---- import ----------------------------------------------------------------------------

std::size_t import_rgbd_folder(const fs::path& in, const fs::path& out,
                               const RgbdImportOptions& options) {
  std::vector<Transform> poses;
  const fs::path pose_file = in / "pose.txt";
  if (fs::exists(pose_file)) {
    std::ifstream p(pose_file);
    std::string line;
    int n = 0;
    while (std::getline(p, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
      std::istringstream s(line);
      double tx, ty, tz, qx, qy, qz, qw;
      if (!(s >> tx >> ty >> tz >> qx >> qy >> qz >> qw)) {
        throw DatasetError(pose_file, "line " + std::to_string(n),
                           "expected 7 numbers \"tx ty tz qx qy qz qw\"");
      }
      const Eigen::Quaterniond q(qw, qx, qy, qz);
      if (std::abs(q.norm() - 1.0) > 1e-3) {
        throw DatasetError(pose_file, "line " + std::to_string(n), "not a unit quaternion");
      }
      Transform T = Transform::Identity();
      T.linear() = q.normalized().toRotationMatrix();
      T.translation() = Eigen::Vector3d(tx, ty, tz);
      poses.push_back(T);
    }
  }

  // The camera is the robot: robot x forward = optical z, y left = -optical x, z up =
  // -optical y. T_robot_camera has the rotation only.
  Transform T_robot_camera = Transform::Identity();
  T_robot_camera.linear() = Calibration::default_T_pantilt_camera(0.0).linear();
  DatasetInfo info;
  info.source = "RGB-D frames imported from " + in.string();
  info.calibration.camera = options.camera;
  DatasetWriter writer(out, info);
  std::size_t n = 0;
  for (;; ++n) {
    const std::string name = std::to_string(n + 1);
    const fs::path colour = in / "color" / (name + ".png");
    if (!fs::exists(colour)) break;
    fs::path depth = in / "depth" / (name + ".png");
    if (!fs::exists(depth)) depth = in / "depth" / (name + ".pgm");
    RawScan raw;
    RgbdFrame f;
    f.camera = options.camera;
    f.depth_units_per_m = options.depth_units_per_m;
    f.T_robot_camera = T_robot_camera;
    f.bgr = read_image(colour, cv::IMREAD_COLOR, CV_8UC3, "8-bit colour image",
                       options.camera.width, options.camera.height);
    f.depth = read_image(depth, cv::IMREAD_ANYDEPTH, CV_16UC1, "16-bit depth image",
                         options.camera.width, options.camera.height);
    if (!poses.empty()) {
      if (n >= poses.size()) {
        throw DatasetError(pose_file, "line " + std::to_string(n + 1),
                           "missing: fewer poses than frames");
      }
      raw.T_odom_robot = poses[n] * T_robot_camera.inverse();
    }
    raw.rgbd = std::move(f);
    writer.add(raw);
  }
  if (n == 0) throw DatasetError(in / "color", "1.png", "missing: no frames to import");
  return n;
}

Calibration read_calibration_file(const fs::path& file) {
  const json root = parse_json_file(file);
  if (!root.is_object()) throw DatasetError(file, "(file)", "must be a JSON object");
  if (root.contains("calibration")) return calibration_from(Field(root, file, "")["calibration"]);
  return calibration_from(Field(root, file, ""));
}

}  // namespace patrol
