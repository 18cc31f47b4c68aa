// Triangle mesh utilities and the OBJ / PLY readers and writers.
#include "sim/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/status_macros.h"

namespace predrecon::sim {
namespace {

// Longest PLY list (a face's vertex count) accepted.
constexpr int kMaxPlyListLength = 1 << 20;

constexpr const char* kStandardNames[kNumStandardMaterials] = {"wall", "roof", "window",
                                                                "door", "trim", "ground"};

absl::StatusOr<std::string> ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open the file"));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return absl::UnavailableError(absl::StrCat(path, ": read error"));
  return ss.str();
}

bool ParseDouble(absl::string_view s, double* out) {
  // absl::SimpleAtod accepts "nan" and "inf"; the caller checks finiteness
  // so that the error says what is wrong.
  return absl::SimpleAtod(s, out);
}

// Splits `text` into lines (handles \n and \r\n).
std::vector<absl::string_view> Lines(absl::string_view text) {
  std::vector<absl::string_view> lines = absl::StrSplit(text, '\n');
  for (auto& l : lines) l = absl::StripSuffix(l, "\r");
  return lines;
}

std::vector<absl::string_view> Tokens(absl::string_view line) {
  return absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
}

// Fan-triangulates polygon `poly` into `mesh`.
void AddPolygon(const std::vector<int>& poly, uint16_t material, TriangleMesh* mesh) {
  for (std::size_t i = 1; i + 1 < poly.size(); ++i) mesh->AddTriangle(poly[0], poly[i], poly[i + 1], material);
}

// ---------------------------------------------------------------- PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParsePlyType(absl::string_view s, PlyType* t) {
  static const std::map<std::string, PlyType, std::less<>> kTypes = {
      {"char", PlyType::kInt8},     {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  auto it = kTypes.find(s);
  if (it == kTypes.end()) return false;
  *t = it->second;
  return true;
}

int PlyTypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8: return 1;
    case PlyType::kInt16:
    case PlyType::kUint16: return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool IsIntegerType(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

double DecodeLittleEndian(const char* p, PlyType t) {
  // The host is little-endian (x86-64, aarch64): memcpy is the decode.
  switch (t) {
    case PlyType::kInt8: { int8_t v; std::memcpy(&v, p, 1); return v; }
    case PlyType::kUint8: { uint8_t v; std::memcpy(&v, p, 1); return v; }
    case PlyType::kInt16: { int16_t v; std::memcpy(&v, p, 2); return v; }
    case PlyType::kUint16: { uint16_t v; std::memcpy(&v, p, 2); return v; }
    case PlyType::kInt32: { int32_t v; std::memcpy(&v, p, 4); return v; }
    case PlyType::kUint32: { uint32_t v; std::memcpy(&v, p, 4); return v; }
    case PlyType::kFloat32: { float v; std::memcpy(&v, p, 4); return v; }
    case PlyType::kFloat64: { double v; std::memcpy(&v, p, 8); return v; }
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
  PlyType type = PlyType::kFloat32;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

// Reads the elements of a PLY body value by value, in ASCII or binary.
class PlyValueReader {
 public:
  PlyValueReader(const std::string& path, absl::string_view body, bool binary, int first_body_line)
      : path_(path), body_(body), binary_(binary), line_(first_body_line) {}

  // Reads one value of type `t` into `out`.
  absl::Status Read(PlyType t, double* out) {
    if (binary_) {
      const int n = PlyTypeSize(t);
      if (pos_ + n > body_.size()) return Error("unexpected end of file");
      *out = DecodeLittleEndian(body_.data() + pos_, t);
      pos_ += n;
      return absl::OkStatus();
    }
    while (token_ >= tokens_.size()) {
      if (pos_ >= body_.size()) return Error("unexpected end of file");
      const std::size_t end = std::min(body_.find('\n', pos_), body_.size());
      line_text_ = body_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_;
      tokens_ = Tokens(absl::StripSuffix(line_text_, "\r"));
      token_ = 0;
    }
    const absl::string_view tok = tokens_[token_++];
    if (!ParseDouble(tok, out)) return Error(absl::StrCat("'", tok, "' is not a number"));
    if (IsIntegerType(t) && *out != std::floor(*out)) {
      return Error(absl::StrCat("'", tok, "' is not an integer"));
    }
    return absl::OkStatus();
  }

  // In ASCII, an element ends its line: extra values are an error.
  absl::Status EndElement() {
    if (!binary_ && token_ < tokens_.size()) return Error("too many values on the line");
    token_ = tokens_.size();
    return absl::OkStatus();
  }

  absl::Status Error(absl::string_view what) const {
    if (binary_) return absl::InvalidArgumentError(absl::StrCat(path_, ": byte ", pos_, ": ", what));
    return absl::InvalidArgumentError(absl::StrCat(path_, ":", line_, ": ", what));
  }

 private:
  const std::string& path_;
  absl::string_view body_;
  bool binary_;
  std::size_t pos_ = 0;
  int line_;
  absl::string_view line_text_;
  std::vector<absl::string_view> tokens_;
  std::size_t token_ = 0;
};

}  // namespace

std::string MaterialName(uint16_t id) {
  if (id < kNumStandardMaterials) return kStandardNames[id];
  return absl::StrCat("material_", id);
}

int MaterialIdFromName(absl::string_view name) {
  for (int i = 0; i < kNumStandardMaterials; ++i) {
    if (name == kStandardNames[i]) return i;
  }
  int id = 0;
  if (absl::ConsumePrefix(&name, "material_") && absl::SimpleAtoi(name, &id) && id >= 0 && id <= 65535) return id;
  return -1;
}

void TriangleMesh::AddTriangle(int a, int b, int c, uint16_t material_id) {
  triangles.emplace_back(a, b, c);
  material_ids.push_back(material_id);
}

void TriangleMesh::Append(const TriangleMesh& other) {
  const int offset = static_cast<int>(vertices_m.size());
  vertices_m.insert(vertices_m.end(), other.vertices_m.begin(), other.vertices_m.end());
  for (const auto& t : other.triangles) triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  material_ids.insert(material_ids.end(), other.material_ids.begin(), other.material_ids.end());
}

Bounds3d TriangleMesh::Bounds() const {
  Bounds3d b;  // empty
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) b.extend(vertices_m[t[k]]);
  }
  return b;
}

Eigen::Vector3d TriangleMesh::FaceNormal(std::size_t t) const {
  const auto& f = triangles[t];
  const Eigen::Vector3d n = (vertices_m[f[1]] - vertices_m[f[0]]).cross(vertices_m[f[2]] - vertices_m[f[0]]);
  const double len = n.norm();
  return len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
}

double TriangleMesh::FaceArea(std::size_t t) const {
  const auto& f = triangles[t];
  return 0.5 * (vertices_m[f[1]] - vertices_m[f[0]]).cross(vertices_m[f[2]] - vertices_m[f[0]]).norm();
}

double TriangleMesh::SurfaceArea() const {
  double a = 0;
  for (std::size_t t = 0; t < triangles.size(); ++t) a += FaceArea(t);
  return a;
}

double TriangleMesh::SignedVolume() const {
  double v = 0;
  for (const auto& f : triangles) {
    v += vertices_m[f[0]].dot(vertices_m[f[1]].cross(vertices_m[f[2]]));
  }
  return v / 6.0;
}

absl::Status TriangleMesh::Validate() const {
  if (triangles.empty()) return absl::InvalidArgumentError("the mesh has no faces");
  if (material_ids.size() != triangles.size()) {
    return absl::InvalidArgumentError(absl::StrCat("the mesh has ", material_ids.size(), " material ids for ",
                                                   triangles.size(), " faces"));
  }
  for (std::size_t i = 0; i < vertices_m.size(); ++i) {
    if (!vertices_m[i].allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("vertex ", i, " has a non-finite coordinate"));
    }
  }
  const int n = static_cast<int>(vertices_m.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[t][k] < 0 || triangles[t][k] >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat("face ", t, " has vertex index ", triangles[t][k], " outside [0, ", n, ")"));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<TriangleMesh> LoadMesh(const std::string& path) {
  const std::string lower = absl::AsciiStrToLower(path);
  if (absl::EndsWith(lower, ".obj")) return LoadObj(path);
  if (absl::EndsWith(lower, ".ply")) return LoadPly(path);
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": unsupported mesh format (expected a .obj or .ply file)"));
}

absl::StatusOr<TriangleMesh> LoadObj(const std::string& path) {
  ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
  TriangleMesh mesh;
  std::map<std::string, uint16_t, std::less<>> custom_ids;
  int next_custom_id = kNumStandardMaterials;
  uint16_t material = MaterialId(Material::kWall);
  const auto lines = Lines(text);
  std::vector<int> poly;
  for (std::size_t li = 0; li < lines.size(); ++li) {
    const int line_no = static_cast<int>(li) + 1;
    auto error = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": ", what));
    };
    absl::string_view line = lines[li];
    if (const auto hash = line.find('#'); hash != absl::string_view::npos) line = line.substr(0, hash);
    const auto tok = Tokens(line);
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      if (tok.size() < 4) return error("a vertex needs 3 coordinates");
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k) {
        if (!ParseDouble(tok[k + 1], &v[k])) return error(absl::StrCat("'", tok[k + 1], "' is not a number"));
      }
      if (!v.allFinite()) return error("vertex coordinate is not finite (NaN or infinity)");
      mesh.vertices_m.push_back(v);
    } else if (tok[0] == "f") {
      if (tok.size() < 4) return error("a face needs at least 3 vertices");
      poly.clear();
      const int n = static_cast<int>(mesh.vertices_m.size());
      for (std::size_t k = 1; k < tok.size(); ++k) {
        const absl::string_view idx_text = tok[k].substr(0, tok[k].find('/'));
        int idx = 0;
        if (!absl::SimpleAtoi(idx_text, &idx)) return error(absl::StrCat("'", tok[k], "' is not a vertex index"));
        if (idx == 0) return error("vertex index 0 (OBJ indices start at 1)");
        const int resolved = idx > 0 ? idx - 1 : n + idx;
        if (resolved < 0 || resolved >= n) {
          return error(absl::StrCat("vertex index ", idx, " out of range (", n, " vertices defined so far)"));
        }
        poly.push_back(resolved);
      }
      AddPolygon(poly, material, &mesh);
    } else if (tok[0] == "usemtl") {
      if (tok.size() < 2) return error("usemtl needs a name");
      const int standard = MaterialIdFromName(tok[1]);
      if (standard >= 0) {
        material = static_cast<uint16_t>(standard);
      } else {
        auto it = custom_ids.find(tok[1]);
        if (it == custom_ids.end()) {
          if (next_custom_id > 65535) return error("too many materials");
          it = custom_ids.emplace(std::string(tok[1]), static_cast<uint16_t>(next_custom_id++)).first;
        }
        material = it->second;
      }
    }
    // vt, vn, o, g, s, mtllib, l, ...: ignored.
  }
  if (mesh.triangles.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": the mesh has no faces"));
  return mesh;
}

absl::StatusOr<TriangleMesh> LoadPly(const std::string& path) {
  ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
  // Header.
  std::size_t pos = 0;
  int line_no = 0;
  auto next_line = [&](absl::string_view* line) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    *line = absl::StripSuffix(absl::string_view(text).substr(pos, end - pos), "\r");
    pos = end + 1;
    ++line_no;
    return true;
  };
  auto error = [&](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": ", what));
  };
  absl::string_view line;
  if (!next_line(&line) || line != "ply") return error("not a PLY file (the first line must be 'ply')");
  bool binary = false;
  bool have_format = false;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (next_line(&line)) {
    const auto tok = Tokens(line);
    if (tok.empty()) continue;
    if (tok[0] == "comment" || tok[0] == "obj_info") continue;
    if (tok[0] == "format") {
      if (tok.size() < 2) return error("format needs a name");
      if (tok[1] == "ascii") {
        binary = false;
      } else if (tok[1] == "binary_little_endian") {
        binary = true;
      } else {
        return error(absl::StrCat("unsupported PLY format '", tok[1],
                                  "' (ascii and binary_little_endian are supported)"));
      }
      have_format = true;
    } else if (tok[0] == "element") {
      std::size_t count = 0;
      if (tok.size() != 3 || !absl::SimpleAtoi(tok[2], &count)) return error("malformed element line");
      elements.push_back({std::string(tok[1]), count, {}});
    } else if (tok[0] == "property") {
      if (elements.empty()) return error("property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.is_list = true;
        if (!ParsePlyType(tok[2], &p.count_type) || !ParsePlyType(tok[3], &p.type)) {
          return error("unknown property type");
        }
        if (!IsIntegerType(p.count_type)) return error("a list count must have an integer type");
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        if (!ParsePlyType(tok[1], &p.type)) return error(absl::StrCat("unknown property type '", tok[1], "'"));
        p.name = std::string(tok[2]);
      } else {
        return error("malformed property line");
      }
      elements.back().properties.push_back(p);
    } else if (tok[0] == "end_header") {
      ended = true;
      break;
    } else {
      return error(absl::StrCat("unknown header line '", line, "'"));
    }
  }
  if (!ended) return error("the header has no end_header");
  if (!have_format) return error("the header has no format line");

  TriangleMesh mesh;
  PlyValueReader reader(path, absl::string_view(text).substr(std::min(pos, text.size())), binary, line_no);
  bool have_vertices = false;
  std::vector<int> poly;
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, iidx = -1, imat = -1;
    for (int k = 0; k < static_cast<int>(e.properties.size()); ++k) {
      const auto& p = e.properties[k];
      if (p.name == "x" && !p.is_list) ix = k;
      if (p.name == "y" && !p.is_list) iy = k;
      if (p.name == "z" && !p.is_list) iz = k;
      if ((p.name == "vertex_indices" || p.name == "vertex_index") && p.is_list) iidx = k;
      if (p.name == "material" && !p.is_list) imat = k;
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": element vertex lacks x, y or z"));
    }
    if (is_face && iidx < 0) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": element face lacks a vertex_indices list"));
    }
    if (is_face && !have_vertices) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": element face comes before element vertex"));
    }
    // An element without properties holds no bytes, whatever its count: nothing
    // to read (fuzz/mesh_ply: 1.8e13 such rows looped for minutes).
    if (e.properties.empty()) continue;
    // A header may promise any count: reserve no more than the file can hold
    // (a vertex takes at least 3 bytes in either form).
    if (is_vertex) mesh.vertices_m.reserve(std::min<std::size_t>(e.count, text.size() / 3 + 1));
    for (std::size_t i = 0; i < e.count; ++i) {
      Eigen::Vector3d v = Eigen::Vector3d::Zero();
      uint16_t material = MaterialId(Material::kWall);
      poly.clear();
      for (int k = 0; k < static_cast<int>(e.properties.size()); ++k) {
        const auto& p = e.properties[k];
        double value = 0;
        if (p.is_list) {
          double count = 0;
          RETURN_IF_ERROR(reader.Read(p.count_type, &count));
          // ASCII gives any number for a list length (fuzz/mesh_ply: 6.7e58 overflowed the int).
          if (!(count >= 0 && count <= kMaxPlyListLength)) {
            return reader.Error(absl::StrCat("list length ", count, " is not in [0, ", kMaxPlyListLength, "]"));
          }
          for (int j = 0; j < static_cast<int>(count); ++j) {
            RETURN_IF_ERROR(reader.Read(p.type, &value));
            if (is_face && k == iidx) {
              if (!IsIntegerType(p.type)) return reader.Error("vertex indices must have an integer type");
              const int n = static_cast<int>(mesh.vertices_m.size());
              if (!(value >= 0 && value < n)) {  // NaN too
                return reader.Error(absl::StrCat("face ", i, ": vertex index ", value,
                                                 " out of range (", n, " vertices)"));
              }
              poly.push_back(static_cast<int>(value));
            }
          }
        } else {
          RETURN_IF_ERROR(reader.Read(p.type, &value));
          if (is_vertex && (k == ix || k == iy || k == iz)) {
            if (!std::isfinite(value)) {
              return reader.Error(absl::StrCat("vertex ", i, ": coordinate ", p.name, " is not finite"));
            }
            v[k == ix ? 0 : (k == iy ? 1 : 2)] = value;
          }
          if (is_face && k == imat) {
            if (value < 0 || value > 65535 || value != std::floor(value)) {
              return reader.Error(absl::StrCat("face ", i, ": material ", value, " is not in [0, 65535]"));
            }
            material = static_cast<uint16_t>(value);
          }
        }
      }
      RETURN_IF_ERROR(reader.EndElement());
      if (is_vertex) mesh.vertices_m.push_back(v);
      if (is_face) {
        if (poly.size() < 3) return reader.Error(absl::StrCat("face ", i, " has fewer than 3 vertices"));
        AddPolygon(poly, material, &mesh);
      }
    }
    if (is_vertex) have_vertices = true;
  }
  if (mesh.triangles.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": the mesh has no faces"));
  return mesh;
}

absl::Status WritePly(const TriangleMesh& mesh, const std::string& path) {
  if (absl::Status s = mesh.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not written: ", s.message()));
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) return absl::UnavailableError(absl::StrCat(path, ": cannot open the file for writing"));
  out << "ply\nformat binary_little_endian 1.0\ncomment predrecon sim mesh, metres, world frame z up\n"
      << "element vertex " << mesh.num_vertices() << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "element face " << mesh.num_triangles()
      << "\nproperty list uchar int vertex_indices\nproperty ushort material\nend_header\n";
  std::string buf;
  buf.reserve(mesh.num_vertices() * 12 + mesh.num_triangles() * 15);
  for (const auto& v : mesh.vertices_m) {
    const float f[3] = {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
    buf.append(reinterpret_cast<const char*>(f), sizeof(f));
  }
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    buf.push_back(3);
    const int32_t idx[3] = {mesh.triangles[t][0], mesh.triangles[t][1], mesh.triangles[t][2]};
    buf.append(reinterpret_cast<const char*>(idx), sizeof(idx));
    const uint16_t m = mesh.material_ids[t];
    buf.append(reinterpret_cast<const char*>(&m), sizeof(m));
  }
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  out.close();
  if (!out) return absl::UnavailableError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

absl::Status WriteObj(const TriangleMesh& mesh, const std::string& path) {
  if (absl::Status s = mesh.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not written: ", s.message()));
  }
  std::ofstream out(path);
  if (!out) return absl::UnavailableError(absl::StrCat(path, ": cannot open the file for writing"));
  out << "# predrecon sim mesh, metres, world frame z up\n";
  char buf[128];
  for (const auto& v : mesh.vertices_m) {
    std::snprintf(buf, sizeof(buf), "v %.9g %.9g %.9g\n", v.x(), v.y(), v.z());
    out << buf;
  }
  int current = -1;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    if (mesh.material_ids[t] != current) {
      current = mesh.material_ids[t];
      out << "usemtl " << MaterialName(mesh.material_ids[t]) << "\n";
    }
    out << "f " << mesh.triangles[t][0] + 1 << " " << mesh.triangles[t][1] + 1 << " " << mesh.triangles[t][2] + 1
        << "\n";
  }
  out.close();
  if (!out) return absl::UnavailableError(absl::StrCat(path, ": write failed"));
  return absl::OkStatus();
}

}  // namespace predrecon::sim
