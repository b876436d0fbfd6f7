#include "core/cloud/ply.hpp"

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <limits>
#include <optional>
#include <ostream>
#include <sstream>
#include <vector>

namespace patrol {
namespace {

static_assert(std::endian::native == std::endian::little,
              "binary PLY is read and written by memcpy on a little-endian host");

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<Type> parse_type(std::string_view name) {
  static constexpr std::array<std::pair<std::string_view, Type>, 16> kNames{{
      {"char", Type::kInt8},
      {"int8", Type::kInt8},
      {"uchar", Type::kUint8},
      {"uint8", Type::kUint8},
      {"short", Type::kInt16},
      {"int16", Type::kInt16},
      {"ushort", Type::kUint16},
      {"uint16", Type::kUint16},
      {"int", Type::kInt32},
      {"int32", Type::kInt32},
      {"uint", Type::kUint32},
      {"uint32", Type::kUint32},
      {"float", Type::kFloat32},
      {"float32", Type::kFloat32},
      {"double", Type::kFloat64},
      {"float64", Type::kFloat64},
  }};
  for (const auto& [n, t] : kNames) {
    if (n == name) return t;
  }
  return std::nullopt;
}

std::size_t type_size(Type t) {
  switch (t) {
    case Type::kInt8:
    case Type::kUint8:
      return 1;
    case Type::kInt16:
    case Type::kUint16:
      return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 0;
}

template <typename T>
T load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

double decode(Type t, const char* p) {
  switch (t) {
    case Type::kInt8:
      return load<std::int8_t>(p);
    case Type::kUint8:
      return load<std::uint8_t>(p);
    case Type::kInt16:
      return load<std::int16_t>(p);
    case Type::kUint16:
      return load<std::uint16_t>(p);
    case Type::kInt32:
      return load<std::int32_t>(p);
    case Type::kUint32:
      return load<std::uint32_t>(p);
    case Type::kFloat32:
      return static_cast<double>(load<float>(p));
    case Type::kFloat64:
      return load<double>(p);
  }
  return 0.0;
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  std::optional<Type> list_count;  ///< set for `property list <count> <item> name`
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
};

enum class Format { kAscii, kBinaryLittleEndian };

struct Header {
  Format format = Format::kAscii;
  std::vector<Element> elements;
};

/// Reports problems as "<source>: <what>" so a user can find the file and fix it.
class Reader {
 public:
  Reader(std::istream& in, std::string_view source) : in_(in), source_(source) {}

  [[noreturn]] void fail(const std::string& what) const { throw PlyError(source_ + ": " + what); }

  Header read_header() {
    std::string line;
    if (!std::getline(in_, line) || strip(line) != "ply") fail("not a PLY file (no 'ply' magic)");
    Header h;
    bool have_format = false;
    for (int n = 2;; ++n) {
      if (!std::getline(in_, line)) fail("header ends before 'end_header'");
      std::istringstream words(strip(line));
      std::string key;
      words >> key;
      auto where = [n] { return "header line " + std::to_string(n) + ": "; };
      if (key.empty() || key == "comment" || key == "obj_info") continue;
      if (key == "end_header") break;
      if (key == "format") {
        std::string fmt, version;
        words >> fmt >> version;
        if (fmt == "ascii") {
          h.format = Format::kAscii;
        } else if (fmt == "binary_little_endian") {
          h.format = Format::kBinaryLittleEndian;
        } else {
          fail(where() + "unsupported format '" + fmt + "' (ascii and binary_little_endian are)");
        }
        if (version != "1.0") fail(where() + "unsupported PLY version '" + version + "'");
        have_format = true;
      } else if (key == "element") {
        Element e;
        std::string count;
        words >> e.name >> count;
        const auto [ptr, ec] = std::from_chars(count.data(), count.data() + count.size(), e.count);
        if (e.name.empty() || ec != std::errc() || ptr != count.data() + count.size()) {
          fail(where() + "bad element declaration '" + strip(line) + "'");
        }
        h.elements.push_back(std::move(e));
      } else if (key == "property") {
        if (h.elements.empty()) fail(where() + "property before any element");
        Property p;
        std::string type;
        words >> type;
        if (type == "list") {
          std::string count_type, item_type;
          words >> count_type >> item_type >> p.name;
          p.list_count = parse_type(count_type);
          const auto item = parse_type(item_type);
          if (!p.list_count || !item) fail(where() + "unknown type in '" + strip(line) + "'");
          p.type = *item;
        } else {
          words >> p.name;
          const auto t = parse_type(type);
          if (!t) fail(where() + "unknown property type '" + type + "'");
          p.type = *t;
        }
        if (p.name.empty()) fail(where() + "property without a name");
        h.elements.back().properties.push_back(std::move(p));
      } else {
        fail(where() + "unknown header keyword '" + key + "'");
      }
    }
    if (!have_format) fail("header has no 'format' line");
    return h;
  }

  /// Reads exactly n bytes or fails with how many were there.
  void read_bytes(char* dst, std::size_t n, const std::string& what) {
    in_.read(dst, static_cast<std::streamsize>(n));
    if (static_cast<std::size_t>(in_.gcount()) != n) {
      fail("file is truncated in " + what + " (" + std::to_string(in_.gcount()) + " of " +
           std::to_string(n) + " bytes present)");
    }
  }

  /// Bytes left in the stream, when the stream can tell.
  std::optional<std::uint64_t> remaining() {
    const auto here = in_.tellg();
    if (here < 0) return std::nullopt;
    in_.seekg(0, std::ios::end);
    const auto end = in_.tellg();
    in_.seekg(here);
    if (end < here) return std::nullopt;
    return static_cast<std::uint64_t>(end - here);
  }

  std::string next_token(const std::string& what) {
    std::string token;
    if (!(in_ >> token)) fail("file is truncated in " + what);
    return token;
  }

  double ascii_value(Type t, const std::string& what) {
    const std::string token = next_token(what);
    double v = 0.0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
    if (ec != std::errc() || ptr != token.data() + token.size()) {
      fail("bad number '" + token + "' in " + what);
    }
    if (t != Type::kFloat32 && t != Type::kFloat64 && v != std::floor(v)) {
      fail("non-integer '" + token + "' for an integer property in " + what);
    }
    return v;
  }

  std::istream& in() { return in_; }

 private:
  static std::string strip(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r");
    const auto e = s.find_last_not_of(" \t\r");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  }

  std::istream& in_;
  std::string source_;
};

/// Where each vertex property goes in the cloud.
struct VertexLayout {
  std::array<int, 3> xyz{-1, -1, -1};
  std::array<int, 3> rgb{-1, -1, -1};
  int colour_valid = -1;
  std::vector<std::pair<int, std::size_t>> fields;  ///< property index -> field index
};

VertexLayout plan_vertex(const Element& vertex, PointCloud& cloud, const Reader& reader) {
  VertexLayout layout;
  static constexpr std::array<std::string_view, 3> kXyz{"x", "y", "z"};
  static constexpr std::array<std::string_view, 3> kRgb{"red", "green", "blue"};
  for (std::size_t i = 0; i < vertex.properties.size(); ++i) {
    const Property& p = vertex.properties[i];
    const int idx = static_cast<int>(i);
    if (p.list_count) reader.fail("vertex property '" + p.name + "' is a list");
    bool placed = false;
    for (std::size_t k = 0; k < 3; ++k) {
      if (p.name == kXyz[k]) layout.xyz[k] = idx, placed = true;
      if (p.name == kRgb[k]) {
        if (p.type != Type::kUint8) reader.fail("colour property '" + p.name + "' is not uchar");
        layout.rgb[k] = idx, placed = true;
      }
    }
    if (p.name == "colour_valid") layout.colour_valid = idx, placed = true;
    if (p.name == "alpha") placed = true;  // no use for transparency in a scan
    if (!placed) {
      if (cloud.field(p.name) != nullptr) reader.fail("vertex property '" + p.name + "' repeats");
      layout.fields.emplace_back(idx, cloud.fields.size());
      cloud.fields.push_back({p.name, {}});
    }
  }
  for (std::size_t k = 0; k < 3; ++k) {
    if (layout.xyz[k] < 0) reader.fail("vertex element has no '" + std::string(kXyz[k]) + "'");
  }
  const int have_rgb = (layout.rgb[0] >= 0) + (layout.rgb[1] >= 0) + (layout.rgb[2] >= 0);
  if (have_rgb != 0 && have_rgb != 3) reader.fail("vertex element has only some of red/green/blue");
  return layout;
}

void store_vertex(const VertexLayout& layout, const double* values, PointCloud& cloud) {
  auto at = [values](int i) { return values[i]; };
  cloud.positions.emplace_back(static_cast<float>(at(layout.xyz[0])),
                               static_cast<float>(at(layout.xyz[1])),
                               static_cast<float>(at(layout.xyz[2])));
  if (layout.rgb[0] >= 0) {
    auto byte = [&](int i) { return static_cast<std::uint8_t>(at(i)); };
    cloud.colours.push_back({byte(layout.rgb[0]), byte(layout.rgb[1]), byte(layout.rgb[2])});
    cloud.colour_valid.push_back(layout.colour_valid < 0 || at(layout.colour_valid) != 0.0);
  }
  for (const auto& [prop, field] : layout.fields) {
    cloud.fields[field].values.push_back(static_cast<float>(at(prop)));
  }
}

void skip_element_binary(Reader& r, const Element& e) {
  std::vector<char> buf(8);
  for (std::uint64_t i = 0; i < e.count; ++i) {
    for (const Property& p : e.properties) {
      std::uint64_t items = 1;
      if (p.list_count) {
        r.read_bytes(buf.data(), type_size(*p.list_count), "element '" + e.name + "'");
        const double n = decode(*p.list_count, buf.data());
        if (n < 0) r.fail("negative list length in element '" + e.name + "'");
        items = static_cast<std::uint64_t>(n);
      }
      const std::uint64_t bytes = items * type_size(p.type);
      r.in().ignore(static_cast<std::streamsize>(bytes));
      if (static_cast<std::uint64_t>(r.in().gcount()) != bytes) {
        r.fail("file is truncated in element '" + e.name + "'");
      }
    }
  }
}

void skip_element_ascii(Reader& r, const Element& e) {
  for (std::uint64_t i = 0; i < e.count; ++i) {
    for (const Property& p : e.properties) {
      std::uint64_t items = 1;
      if (p.list_count) {
        const double n = r.ascii_value(*p.list_count, "element '" + e.name + "'");
        if (n < 0) r.fail("negative list length in element '" + e.name + "'");
        items = static_cast<std::uint64_t>(n);
      }
      for (std::uint64_t k = 0; k < items; ++k) r.next_token("element '" + e.name + "'");
    }
  }
}

void read_vertices_binary(Reader& r, const Element& e, const VertexLayout& layout,
                          PointCloud& cloud) {
  std::size_t stride = 0;
  for (const Property& p : e.properties) stride += type_size(p.type);
  // Check the claimed count against what the stream holds before allocating for it, so a
  // header that lies (or a truncated download) is an error, not a huge allocation.
  if (const auto left = r.remaining()) {
    const std::uint64_t need = e.count * stride;
    if (e.count > std::numeric_limits<std::uint64_t>::max() / std::max<std::size_t>(stride, 1) ||
        need > *left) {
      r.fail("header declares " + std::to_string(e.count) + " vertices (" + std::to_string(need) +
             " bytes) but only " + std::to_string(*left) +
             " bytes follow: the file is truncated or its header is wrong");
    }
  }
  cloud.reserve(static_cast<std::size_t>(e.count));
  std::vector<double> values(e.properties.size());
  constexpr std::size_t kChunkVertices = 1 << 16;
  std::vector<char> chunk(kChunkVertices * stride);
  for (std::uint64_t done = 0; done < e.count;) {
    const auto n =
        static_cast<std::size_t>(std::min<std::uint64_t>(kChunkVertices, e.count - done));
    r.read_bytes(
        chunk.data(), n * stride,
        "vertex data after vertex " + std::to_string(done) + " of " + std::to_string(e.count));
    for (std::size_t v = 0; v < n; ++v) {
      const char* p = chunk.data() + v * stride;
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        values[k] = decode(e.properties[k].type, p);
        p += type_size(e.properties[k].type);
      }
      store_vertex(layout, values.data(), cloud);
    }
    done += n;
  }
}

void read_vertices_ascii(Reader& r, const Element& e, const VertexLayout& layout,
                         PointCloud& cloud) {
  // An ASCII vertex takes at least two bytes per property; reserving only what that
  // bound allows keeps a lying header from allocating without limit.
  std::uint64_t reserve = std::min<std::uint64_t>(e.count, 1U << 20);
  if (const auto left = r.remaining()) reserve = std::min(reserve, *left / 2);
  cloud.reserve(static_cast<std::size_t>(reserve));
  std::vector<double> values(e.properties.size());
  for (std::uint64_t v = 0; v < e.count; ++v) {
    const std::string what = "vertex " + std::to_string(v) + " of " + std::to_string(e.count);
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      values[k] = r.ascii_value(e.properties[k].type, what);
    }
    store_vertex(layout, values.data(), cloud);
  }
}

}  // namespace

PointCloud read_ply(std::istream& in, std::string_view source) {
  Reader r(in, source);
  const Header header = r.read_header();
  PointCloud cloud;
  bool have_vertex = false;
  for (const Element& e : header.elements) {
    if (e.name != "vertex") {
      header.format == Format::kAscii ? skip_element_ascii(r, e) : skip_element_binary(r, e);
      continue;
    }
    if (have_vertex) r.fail("more than one vertex element");
    have_vertex = true;
    const VertexLayout layout = plan_vertex(e, cloud, r);
    if (layout.rgb[0] >= 0) {
      cloud.colours.clear();
      cloud.colour_valid.clear();
    }
    header.format == Format::kAscii ? read_vertices_ascii(r, e, layout, cloud)
                                    : read_vertices_binary(r, e, layout, cloud);
  }
  if (!have_vertex) r.fail("no vertex element");
  if (header.format == Format::kBinaryLittleEndian) {
    if (in.peek() != std::char_traits<char>::eof()) {
      r.fail("data continues after the last element: the header's counts are wrong");
    }
  } else {
    std::string extra;
    if (in >> extra) r.fail("data continues after the last element ('" + extra + "')");
  }
  return cloud;
}

PointCloud read_ply(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw PlyError(path.string() + ": cannot open for reading");
  return read_ply(in, path.string());
}

void write_ply(std::ostream& out, const PointCloud& cloud) {
  if (!cloud.valid()) throw PlyError("write_ply: the cloud's attribute arrays differ in length");
  for (const ScalarField& f : cloud.fields) {
    if (f.name.empty() || f.name.find_first_of(" \t\r\n") != std::string::npos) {
      throw PlyError("write_ply: field name '" + f.name + "' is not a valid PLY property name");
    }
  }
  const bool colour = cloud.has_colour();
  bool some_uncoloured = false;
  for (std::uint8_t v : cloud.colour_valid) some_uncoloured |= v == 0;

  out << "ply\nformat binary_little_endian 1.0\ncomment written by patrold\n"
      << "element vertex " << cloud.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n";
  if (colour) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (some_uncoloured) out << "property uchar colour_valid\n";
  for (const ScalarField& f : cloud.fields) out << "property float " << f.name << "\n";
  out << "end_header\n";

  const std::size_t stride =
      std::size_t{12} + (colour ? 3U : 0U) + (some_uncoloured ? 1U : 0U) + 4 * cloud.fields.size();
  constexpr std::size_t kChunkVertices = 1 << 16;
  std::vector<char> chunk(kChunkVertices * stride);
  for (std::size_t first = 0; first < cloud.size(); first += kChunkVertices) {
    const std::size_t n = std::min(kChunkVertices, cloud.size() - first);
    char* p = chunk.data();
    for (std::size_t i = first; i < first + n; ++i) {
      std::memcpy(p, cloud.positions[i].data(), 12);
      p += 12;
      if (colour) {
        const Rgb c = cloud.colours[i];
        *p++ = static_cast<char>(c.r);
        *p++ = static_cast<char>(c.g);
        *p++ = static_cast<char>(c.b);
      }
      if (some_uncoloured) *p++ = static_cast<char>(cloud.colour_valid[i]);
      for (const ScalarField& f : cloud.fields) {
        std::memcpy(p, &f.values[i], 4);
        p += 4;
      }
    }
    out.write(chunk.data(), static_cast<std::streamsize>(n * stride));
  }
  if (!out) throw PlyError("write_ply: the output stream failed");
}

void write_ply(const std::filesystem::path& path, const PointCloud& cloud) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  try {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw PlyError(path.string() + ": cannot open for writing");
    write_ply(out, cloud);
    out.close();
    if (!out) throw PlyError(path.string() + ": write failed (disk full?)");
    std::filesystem::rename(tmp, path);
  } catch (const std::filesystem::filesystem_error& e) {
    std::filesystem::remove(tmp);
    throw PlyError(path.string() + ": cannot move the written file into place: " + e.what());
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
}

}  // namespace patrol
