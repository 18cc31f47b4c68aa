#include "core/point_cloud_io.h"

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>
#include <numeric>
#include <random>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "absl/types/span.h"
#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace predrecon {
namespace {

pcl::PointCloud<pcl::PointNormal> ToPcl(const PointCloud3f& cloud) {
  pcl::PointCloud<pcl::PointNormal> out;
  out.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    out[i].x = cloud.points_m[i].x();
    out[i].y = cloud.points_m[i].y();
    out[i].z = cloud.points_m[i].z();
    const Eigen::Vector3f n = cloud.has_normals() ? cloud.normals[i] : Eigen::Vector3f::Zero();
    out[i].normal_x = n.x();
    out[i].normal_y = n.y();
    out[i].normal_z = n.z();
  }
  return out;
}

template <typename Writer>
absl::Status Write(const std::string& path, const PointCloud3f& cloud, Writer write) {
  int rc = 0;
  if (cloud.has_normals()) {
    rc = write(ToPcl(cloud));
  } else {
    pcl::PointCloud<pcl::PointXYZ> xyz;
    xyz.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      xyz[i].x = cloud.points_m[i].x();
      xyz[i].y = cloud.points_m[i].y();
      xyz[i].z = cloud.points_m[i].z();
    }
    rc = write(xyz);
  }
  if (rc != 0) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

}  // namespace

absl::Status WritePly(const std::string& path, const PointCloud3f& cloud) {
  if (cloud.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": nothing to write (empty cloud)"));
  return Write(path, cloud, [&](const auto& pc) { return pcl::io::savePLYFileBinary(path, pc); });
}

absl::Status WritePcd(const std::string& path, const PointCloud3f& cloud) {
  if (cloud.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": nothing to write (empty cloud)"));
  return Write(path, cloud, [&](const auto& pc) { return pcl::io::savePCDFileBinary(path, pc); });
}

// The readers are our own, not PCL's: PCL 1.13's PCD and PLY readers trust
// their headers and crashed on malformed ones (a null dereference, a
// 100 TB allocation, reads past the data: fuzz/point_cloud). These accept
// what WritePly / WritePcd and common tools write, check every size against
// the file, and answer INVALID_ARGUMENT for anything else.
namespace {

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseScalarType(absl::string_view s, ScalarType* t) {
  static const std::pair<const char*, ScalarType> kNames[] = {
      {"char", ScalarType::kInt8},     {"int8", ScalarType::kInt8},       {"uchar", ScalarType::kUint8},
      {"uint8", ScalarType::kUint8},   {"short", ScalarType::kInt16},     {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUint16}, {"uint16", ScalarType::kUint16},   {"int", ScalarType::kInt32},
      {"int32", ScalarType::kInt32},   {"uint", ScalarType::kUint32},     {"uint32", ScalarType::kUint32},
      {"float", ScalarType::kFloat32}, {"float32", ScalarType::kFloat32}, {"double", ScalarType::kFloat64},
      {"float64", ScalarType::kFloat64}};
  for (const auto& [name, type] : kNames) {
    if (s == name) {
      *t = type;
      return true;
    }
  }
  return false;
}

int ScalarSize(ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: case ScalarType::kUint8: return 1;
    case ScalarType::kInt16: case ScalarType::kUint16: return 2;
    case ScalarType::kInt32: case ScalarType::kUint32: case ScalarType::kFloat32: return 4;
    case ScalarType::kFloat64: return 8;
  }
  return 1;
}

// A little-endian scalar at `p` (the caller checked the bytes are there).
double DecodeScalar(const char* p, ScalarType t) {
  switch (t) {
    case ScalarType::kInt8: { int8_t v; std::memcpy(&v, p, 1); return v; }
    case ScalarType::kUint8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
    case ScalarType::kInt16: { int16_t v; std::memcpy(&v, p, 2); return v; }
    case ScalarType::kUint16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
    case ScalarType::kInt32: { int32_t v; std::memcpy(&v, p, 4); return v; }
    case ScalarType::kUint32: { uint32_t v; std::memcpy(&v, p, 4); return v; }
    case ScalarType::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
    case ScalarType::kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
  }
  return 0.0;
}

// Which of x, y, z, nx, ny, nz a property or field name is (-1: none).
int CoordinateSlot(absl::string_view name) {
  static const char* const kNames[][2] = {{"x", "x"},   {"y", "y"},   {"z", "z"},
                                          {"nx", "normal_x"}, {"ny", "normal_y"}, {"nz", "normal_z"}};
  for (int i = 0; i < 6; ++i) {
    if (name == kNames[i][0] || name == kNames[i][1]) return i;
  }
  return -1;
}

// One property (PLY) or field (PCD): its type, element count (PCD COUNT; 1
// in PLY) or, for a PLY list, the count's type, and its coordinate slot.
struct Property {
  ScalarType type = ScalarType::kFloat32;
  int count = 1;
  bool is_list = false;
  ScalarType list_count_type = ScalarType::kUint8;
  int slot = -1;
};

// Cursor over the body: binary reads with bounds, or ASCII tokens.
class Body {
 public:
  Body(const std::string& data, size_t offset) : data_(data), pos_(offset) {}
  size_t remaining() const { return data_.size() - pos_; }
  bool Binary(ScalarType t, double* v) {
    const size_t n = ScalarSize(t);
    if (remaining() < n) return false;
    *v = DecodeScalar(data_.data() + pos_, t);
    pos_ += n;
    return true;
  }
  bool Token(double* v) {
    while (pos_ < data_.size() && absl::ascii_isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    const size_t start = pos_;
    while (pos_ < data_.size() && !absl::ascii_isspace(static_cast<unsigned char>(data_[pos_]))) ++pos_;
    if (pos_ == start || pos_ - start > 64) return false;
    return absl::SimpleAtod(absl::string_view(data_).substr(start, pos_ - start), v);
  }
  bool Read(bool binary, ScalarType t, double* v) { return binary ? Binary(t, v) : Token(v); }

 private:
  const std::string& data_;
  size_t pos_;
};

absl::StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot be read"));
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The header's lines up to and including the one `last` names, and the
// offset of the body after it. At most 256 lines of at most 4096 bytes.
bool HeaderLines(const std::string& data, absl::string_view last, std::vector<std::string>* lines, size_t* body) {
  size_t pos = 0;
  for (int n = 0; n < 256 && pos < data.size(); ++n) {
    size_t end = data.find('\n', pos);
    if (end == std::string::npos || end - pos > 4096) return false;
    std::string line = data.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = end + 1;
    lines->push_back(line);
    if (absl::StartsWith(line, last)) {
      *body = pos;
      return true;
    }
  }
  return false;
}

// Points (and normals when all of nx, ny, nz are there) of `count` records
// of `props`, in `binary` or ASCII form; `skip_after` records of other
// elements are not read.
absl::StatusOr<PointCloud3f> ReadRecords(Body& body, bool binary, const std::vector<Property>& props, int64_t count,
                                         const std::string& path) {
  bool have[6] = {false, false, false, false, false, false};
  uint64_t min_bytes = 0;
  for (const Property& p : props) {
    if (p.slot >= 0) have[p.slot] = true;
    min_bytes += p.is_list ? ScalarSize(p.list_count_type) : uint64_t(ScalarSize(p.type)) * p.count;
  }
  if (!have[0] || !have[1] || !have[2]) return absl::InvalidArgumentError(absl::StrCat(path, ": no x, y and z"));
  const bool normals = have[3] && have[4] && have[5];
  // Every record needs at least min_bytes (binary) or two characters a value (ASCII).
  const uint64_t need = binary ? min_bytes * count : uint64_t(count) * props.size() * 2;
  if (need > body.remaining()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": ", count, " points need at least ", need, " bytes, the file has ", body.remaining()));
  }
  PointCloud3f out;
  out.points_m.reserve(count);
  if (normals) out.normals.reserve(count);
  for (int64_t i = 0; i < count; ++i) {
    double v[6] = {0, 0, 0, 0, 0, 0};
    for (const Property& p : props) {
      int n = p.count;
      double value = 0.0;
      if (p.is_list) {
        if (!body.Read(binary, p.list_count_type, &value) || !(value >= 0.0 && value <= 1 << 20)) {
          return absl::InvalidArgumentError(absl::StrCat(path, ": point ", i, ": bad list length"));
        }
        n = static_cast<int>(value);
      }
      for (int k = 0; k < n; ++k) {
        if (!body.Read(binary, p.type, &value)) {
          return absl::InvalidArgumentError(absl::StrCat(path, ": point ", i, ": truncated or not a number"));
        }
        if (k == 0 && p.slot >= 0 && !p.is_list) v[p.slot] = value;
      }
    }
    out.points_m.emplace_back(float(v[0]), float(v[1]), float(v[2]));
    if (normals) out.normals.emplace_back(float(v[3]), float(v[4]), float(v[5]));
  }
  return out;
}

absl::StatusOr<PointCloud3f> ReadPly(const std::string& path, const std::string& data) {
  auto bad = [&](const std::string& what) { return absl::InvalidArgumentError(absl::StrCat(path, ": ", what)); };
  std::vector<std::string> lines;
  size_t body_at = 0;
  if (!absl::StartsWith(data, "ply") || !HeaderLines(data, "end_header", &lines, &body_at)) {
    return bad("not a PLY file (no ply ... end_header)");
  }
  bool binary = false, have_format = false;
  struct Element {
    std::string name;
    int64_t count = 0;
    std::vector<Property> props;
  };
  std::vector<Element> elements;
  for (size_t n = 1; n + 1 < lines.size(); ++n) {
    const std::vector<absl::string_view> t = absl::StrSplit(lines[n], ' ', absl::SkipEmpty());
    if (t.empty() || t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format" && t.size() == 3) {
      if (t[1] == "ascii") binary = false;
      else if (t[1] == "binary_little_endian") binary = true;
      else return bad(absl::StrCat("unsupported PLY format '", t[1], "'"));
      have_format = true;
    } else if (t[0] == "element" && t.size() == 3) {
      Element e;
      e.name = std::string(t[1]);
      if (!absl::SimpleAtoi(t[2], &e.count) || e.count < 0 || e.count > (int64_t{1} << 31)) {
        return bad(absl::StrCat("bad element count '", t[2], "'"));
      }
      elements.push_back(std::move(e));
    } else if (t[0] == "property" && !elements.empty()) {
      Property p;
      if (t.size() == 3 && ParseScalarType(t[1], &p.type)) {
        p.slot = CoordinateSlot(t[2]);
      } else if (t.size() == 5 && t[1] == "list" && ParseScalarType(t[2], &p.list_count_type) &&
                 ParseScalarType(t[3], &p.type)) {
        p.is_list = true;
      } else {
        return bad(absl::StrCat("bad property line '", lines[n].substr(0, 64), "'"));
      }
      elements.back().props.push_back(p);
    } else {
      return bad(absl::StrCat("unexpected header line '", lines[n].substr(0, 64), "'"));
    }
  }
  if (!have_format) return bad("no format line");
  Body body(data, body_at);
  for (const Element& e : elements) {
    if (e.name == "vertex") return ReadRecords(body, binary, e.props, e.count, path);
    // An element before the vertices: read through it.
    std::vector<Property> skip = e.props;
    for (Property& p : skip) p.slot = -1;
    skip.push_back(Property{ScalarType::kUint8, 0, false, ScalarType::kUint8, 0});  // x
    skip.push_back(Property{ScalarType::kUint8, 0, false, ScalarType::kUint8, 1});  // y
    skip.push_back(Property{ScalarType::kUint8, 0, false, ScalarType::kUint8, 2});  // z
    absl::StatusOr<PointCloud3f> skipped = ReadRecords(body, binary, skip, e.count, path);
    if (!skipped.ok()) return skipped.status();
  }
  return bad("no vertex element");
}

absl::StatusOr<PointCloud3f> ReadPcd(const std::string& path, const std::string& data) {
  auto bad = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a PCD file this reader accepts: ", what));
  };
  std::vector<std::string> lines;
  size_t body_at = 0;
  if (!HeaderLines(data, "DATA", &lines, &body_at)) return bad("no DATA line");
  std::vector<std::string> fields, types;
  std::vector<int> sizes, counts;
  int64_t width = -1, height = 1, points = -1;
  bool binary = false;
  for (const std::string& line : lines) {
    const std::vector<absl::string_view> t = absl::StrSplit(line, ' ', absl::SkipEmpty());
    if (t.empty() || t[0][0] == '#') continue;
    const absl::Span<const absl::string_view> args = absl::MakeConstSpan(t).subspan(1);
    auto ints = [&](std::vector<int>* out) {
      for (absl::string_view a : args) {
        int v = 0;
        if (!absl::SimpleAtoi(a, &v)) return false;
        out->push_back(v);
      }
      return true;
    };
    auto one = [&](int64_t* out) {
      return args.size() == 1 && absl::SimpleAtoi(args[0], out) && *out >= 0 && *out <= (int64_t{1} << 31);
    };
    if (t[0] == "VERSION" || t[0] == "VIEWPOINT") {
      continue;
    } else if (t[0] == "FIELDS") {
      for (absl::string_view a : args) fields.emplace_back(a);
    } else if (t[0] == "SIZE") {
      if (!ints(&sizes)) return bad("SIZE");
    } else if (t[0] == "TYPE") {
      for (absl::string_view a : args) types.emplace_back(a);
    } else if (t[0] == "COUNT") {
      if (!ints(&counts)) return bad("COUNT");
    } else if (t[0] == "WIDTH") {
      if (!one(&width)) return bad("WIDTH");
    } else if (t[0] == "HEIGHT") {
      if (!one(&height)) return bad("HEIGHT");
    } else if (t[0] == "POINTS") {
      if (!one(&points)) return bad("POINTS");
    } else if (t[0] == "DATA") {
      if (args.size() != 1 || (args[0] != "ascii" && args[0] != "binary")) return bad("DATA must be ascii or binary");
      binary = args[0] == "binary";
    } else {
      return bad(absl::StrCat("unknown keyword '", t[0].substr(0, 32), "'"));
    }
  }
  if (counts.empty()) counts.assign(fields.size(), 1);
  if (fields.empty() || sizes.size() != fields.size() || types.size() != fields.size() ||
      counts.size() != fields.size()) {
    return bad("FIELDS, SIZE, TYPE and COUNT differ in length");
  }
  if (points < 0) points = width * height;
  if (width < 0 || width * height != points) return bad("WIDTH x HEIGHT is not POINTS");
  std::vector<Property> props;
  for (size_t i = 0; i < fields.size(); ++i) {
    Property p;
    const int s = sizes[i];
    const std::string& ty = types[i];
    if (ty == "F" && s == 4) p.type = ScalarType::kFloat32;
    else if (ty == "F" && s == 8) p.type = ScalarType::kFloat64;
    else if (ty == "I" && s == 1) p.type = ScalarType::kInt8;
    else if (ty == "I" && s == 2) p.type = ScalarType::kInt16;
    else if (ty == "I" && s == 4) p.type = ScalarType::kInt32;
    else if (ty == "U" && s == 1) p.type = ScalarType::kUint8;
    else if (ty == "U" && s == 2) p.type = ScalarType::kUint16;
    else if (ty == "U" && s == 4) p.type = ScalarType::kUint32;
    else return bad(absl::StrCat("field ", fields[i], ": TYPE ", ty, " SIZE ", s));
    if (counts[i] < 1 || counts[i] > 1024) return bad(absl::StrCat("field ", fields[i], ": COUNT ", counts[i]));
    p.count = counts[i];
    p.slot = CoordinateSlot(fields[i]);
    props.push_back(p);
  }
  Body body(data, body_at);
  return ReadRecords(body, binary, props, points, path);
}

}  // namespace

absl::StatusOr<PointCloud3f> ReadPointCloud(const std::string& path) {
  if (!std::filesystem::exists(path)) return absl::NotFoundError(absl::StrCat(path, ": no such file"));
  const bool ply = absl::EndsWith(path, ".ply"), pcd = absl::EndsWith(path, ".pcd");
  if (!ply && !pcd) return absl::InvalidArgumentError(absl::StrCat(path, ": expected a .ply or .pcd file"));
  ASSIGN_OR_RETURN(const std::string data, ReadWholeFile(path));
  return ply ? ReadPly(path, data) : ReadPcd(path, data);
}

PointCloud3f Downsample(const PointCloud3f& cloud, std::size_t n, uint64_t seed) {
  if (cloud.size() <= n) return cloud;
  // Partial Fisher-Yates with our own index mapping (std distributions differ
  // between standard libraries; this stays the same everywhere).
  std::vector<uint32_t> index(cloud.size());
  std::iota(index.begin(), index.end(), 0u);
  std::mt19937_64 rng(seed);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = i + static_cast<std::size_t>(rng() % (cloud.size() - i));
    std::swap(index[i], index[j]);
  }
  index.resize(n);
  std::sort(index.begin(), index.end());
  PointCloud3f out;
  out.points_m.reserve(n);
  for (uint32_t i : index) out.points_m.push_back(cloud.points_m[i]);
  if (cloud.has_normals()) {
    out.normals.reserve(n);
    for (uint32_t i : index) out.normals.push_back(cloud.normals[i]);
  }
  return out;
}

}  // namespace predrecon
