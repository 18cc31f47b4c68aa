// Triangle meshes of the simulator: the building (target) and the ground,
// with one material id per face; loading from OBJ / PLY files and writing
// them back.
//
// Frame: the world frame W (right-handed, z up), metres. Triangles are wound
// counter-clockwise seen from outside, so the face normal
// (v1 - v0) x (v2 - v0) points out of a closed mesh.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/geometry.h"

namespace predrecon::sim {

// Material ids the generator and the renderer know. Meshes may carry other
// ids (e.g. from OBJ `usemtl` names); the renderer gives those a generic
// texture.
enum class Material : uint16_t {
  kWall = 0,
  kRoof = 1,
  kWindow = 2,
  kDoor = 3,
  kTrim = 4,
  kGround = 5,
};
inline constexpr uint16_t kNumStandardMaterials = 6;

inline constexpr uint16_t MaterialId(Material m) { return static_cast<uint16_t>(m); }

// "wall", "roof", "window", "door", "trim", "ground" for the standard ids,
// "material_<id>" for others.
std::string MaterialName(uint16_t id);
// The inverse of MaterialName (case-sensitive); -1 for any other name.
int MaterialIdFromName(absl::string_view name);

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices_m;
  std::vector<Eigen::Vector3i> triangles;  // indices into vertices_m
  std::vector<uint16_t> material_ids;      // one per triangle

  std::size_t num_vertices() const { return vertices_m.size(); }
  std::size_t num_triangles() const { return triangles.size(); }
  bool empty() const { return triangles.empty(); }

  // Adds a triangle (indices into vertices_m, not checked here).
  void AddTriangle(int a, int b, int c, uint16_t material_id);
  // Appends another mesh's vertices and faces (indices are shifted).
  void Append(const TriangleMesh& other);

  // Axis-aligned bounds of the vertices that faces use; empty box when there
  // are no faces.
  Bounds3d Bounds() const;
  // Unit normal (v1 - v0) x (v2 - v0) of face `t`; zero for a degenerate face.
  Eigen::Vector3d FaceNormal(std::size_t t) const;
  double FaceArea(std::size_t t) const;
  double SurfaceArea() const;
  // Signed volume enclosed (positive for a closed, outward-wound mesh).
  double SignedVolume() const;

  // OK, or kInvalidArgument naming the first problem: no faces, a
  // non-finite coordinate, an index out of range, a material array of the
  // wrong size.
  absl::Status Validate() const;
};

// Loads an OBJ or PLY file, chosen by the extension (.obj / .ply, any case).
// Errors: kNotFound when the file cannot be opened; kInvalidArgument for an
// unsupported extension or format, or bad content (the message names the
// file and the line, or the byte offset in binary PLY).
absl::StatusOr<TriangleMesh> LoadMesh(const std::string& path);

// Wavefront OBJ: `v x y z [w]`, `f` with 3 or more vertices (fan
// triangulated), index forms i, i/t, i//n, i/t/n, negative (relative)
// indices; `usemtl NAME` sets the material of the faces that follow
// (MaterialIdFromName's names keep their ids, other names get ids from
// kNumStandardMaterials on, in order of first use; faces before any
// `usemtl` are walls). Other statements are ignored.
absl::StatusOr<TriangleMesh> LoadObj(const std::string& path);

// PLY, `format ascii 1.0` or `format binary_little_endian 1.0`: element
// `vertex` with float/double (any scalar type) properties x, y, z; element
// `face` with a list property `vertex_indices` (or `vertex_index`) of any
// integer count and index types, fan triangulated; optional scalar face
// property `material` (the material id). Other elements and properties are
// skipped.
absl::StatusOr<TriangleMesh> LoadPly(const std::string& path);

// Writes binary little-endian PLY (float x, y, z; uchar/int face lists;
// ushort `material`). Errors: kInvalidArgument for an invalid mesh,
// kUnavailable when the file cannot be written.
absl::Status WritePly(const TriangleMesh& mesh, const std::string& path);

// Writes OBJ with one `usemtl MaterialName(id)` group per run of faces of
// one material, so LoadObj restores the ids. Errors as WritePly.
absl::Status WriteObj(const TriangleMesh& mesh, const std::string& path);

}  // namespace predrecon::sim
