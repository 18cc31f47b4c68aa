// Tests of sim/mesh.h and sim/scene.h: OBJ / PLY loading, its errors, and
// the round trip through the writers.
#include "sim/mesh.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "sim/scene.h"

namespace predrecon::sim {
namespace {

using ::testing::HasSubstr;

std::string WriteTemp(const std::string& name, const std::string& content) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream out(path, std::ios::binary);
  out << content;
  return path;
}

TEST(ObjTest, LoadsQuadsNegativeIndicesSlashFormsAndMaterials) {
  const std::string path = WriteTemp("a.obj",
                                     "# a unit square and a triangle\n"
                                     "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                     "vt 0 0\nvn 0 0 1\n"
                                     "usemtl roof\n"
                                     "f 1/1/1 2/1/1 3/1/1 4/1/1\n"
                                     "v 0 0 2\n"
                                     "usemtl marble\n"
                                     "f -5//1 -4//1 -1//1\n"
                                     "usemtl granite\n"
                                     "f 1 2 5\n"
                                     "usemtl marble\n"
                                     "f 2 3 5\n");
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->num_vertices(), 5u);
  ASSERT_EQ(mesh->num_triangles(), 5u);  // quad -> 2, then 3 triangles
  EXPECT_EQ(mesh->triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh->triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh->triangles[2], Eigen::Vector3i(0, 1, 4));
  EXPECT_EQ(mesh->material_ids[0], MaterialId(Material::kRoof));
  EXPECT_EQ(mesh->material_ids[2], kNumStandardMaterials);      // first custom name
  EXPECT_EQ(mesh->material_ids[3], kNumStandardMaterials + 1);  // second custom name
  EXPECT_EQ(mesh->material_ids[4], kNumStandardMaterials);      // same name, same id
  EXPECT_NEAR(mesh->SurfaceArea(), 1.0 + 1.0 + 1.0 + 0.5 * std::sqrt(5.0), 1e-9);
}

TEST(ObjTest, Errors) {
  struct Case {
    std::string content, message;
    absl::StatusCode code;
  };
  const Case cases[] = {
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", ":4: vertex index 4 out of range", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", ":4: vertex index 0", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -4 1 2\n", ":4: vertex index -4 out of range", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", ":2: vertex coordinate is not finite", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 x 0\n", ":2: 'x' is not a number", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 0 0\nf 1 2\n", ":3: a face needs at least 3 vertices", absl::StatusCode::kInvalidArgument},
      {"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "has no faces", absl::StatusCode::kInvalidArgument},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string path = WriteTemp("bad" + std::to_string(i++) + ".obj", c.content);
    auto mesh = LoadObj(path);
    ASSERT_FALSE(mesh.ok()) << c.content;
    EXPECT_EQ(mesh.status().code(), c.code) << c.content;
    EXPECT_THAT(std::string(mesh.status().message()), HasSubstr(path)) << c.content;
    EXPECT_THAT(std::string(mesh.status().message()), HasSubstr(c.message)) << c.content;
  }
}

TEST(MeshFileTest, MissingFileAndUnsupportedFormat) {
  auto missing = LoadMesh(::testing::TempDir() + "/does_not_exist.obj");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("does_not_exist.obj"));
  auto stl = LoadMesh(WriteTemp("a.stl", "solid x\n"));
  EXPECT_EQ(stl.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(stl.status().message()), HasSubstr("unsupported mesh format"));
}

TEST(PlyTest, LoadsAsciiWithMaterialAndPolygons) {
  const std::string path = WriteTemp("a.ply",
                                     "ply\nformat ascii 1.0\ncomment test\n"
                                     "element vertex 5\nproperty double x\nproperty double y\nproperty double z\n"
                                     "property uchar red\n"
                                     "element face 2\nproperty list uchar int vertex_indices\nproperty ushort material\n"
                                     "end_header\n"
                                     "0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n0 0 1 5\n"
                                     "4 0 1 2 3 1\n3 0 1 4 7\n");
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->num_vertices(), 5u);
  ASSERT_EQ(mesh->num_triangles(), 3u);
  EXPECT_EQ(mesh->material_ids, (std::vector<uint16_t>{1, 1, 7}));
  EXPECT_EQ(mesh->vertices_m[4], Eigen::Vector3d(0, 0, 1));
}

std::string BinaryPly(bool bad_index) {
  std::string s =
      "ply\nformat binary_little_endian 1.0\n"
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list int uint vertex_indices\nend_header\n";
  const float v[9] = {0, 0, 0, 2, 0, 0, 0, 2, 0};
  s.append(reinterpret_cast<const char*>(v), sizeof(v));
  const int32_t count = 3;
  const uint32_t idx[3] = {0, 1, bad_index ? 9u : 2u};
  s.append(reinterpret_cast<const char*>(&count), 4);
  s.append(reinterpret_cast<const char*>(idx), sizeof(idx));
  return s;
}

TEST(PlyTest, LoadsBinaryLittleEndianWithIntCounts) {
  auto mesh = LoadPly(WriteTemp("b.ply", BinaryPly(false)));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  ASSERT_EQ(mesh->num_triangles(), 1u);
  EXPECT_NEAR(mesh->SurfaceArea(), 2.0, 1e-9);
  EXPECT_EQ(mesh->material_ids[0], MaterialId(Material::kWall));
}

TEST(PlyTest, Errors) {
  struct Case {
    std::string content, message;
  };
  const std::string header3 =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const Case cases[] = {
      {BinaryPly(true), "byte 52: face 0: vertex index 9 out of range"},
      {header3 + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ":13: face 0: vertex index 3 out of range"},
      {header3 + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", ":11: vertex 1: coordinate y is not finite"},
      {header3 + "0 0 0\n1 0 0\n", "unexpected end of file"},
      {header3 + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "face 0 has fewer than 3 vertices"},
      {"ply\nformat binary_big_endian 1.0\nend_header\n", ":2: unsupported PLY format 'binary_big_endian'"},
      {"solid\n", ":1: not a PLY file"},
      // Found by fuzz/mesh_ply (fuzz/regressions/mesh_ply/): an ASCII list
      // length beyond int, a vertex count no file can hold; and a NaN index.
      {header3 + "0 0 0\n1 0 0\n0 1 0\n6.66667e+58 0 1 2\n", "list length 6.66667e+58 is not in [0, 1048576]"},
      {header3 + "0 0 0\n1 0 0\n0 1 0\n3 0 nan 2\n", "'nan' is not an integer"},
      {"ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n",
       "unexpected end of file"},
      {"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 0\nproperty list uchar int vertex_indices\nend_header\n",
       "has no faces"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string path = WriteTemp("bad" + std::to_string(i++) + ".ply", c.content);
    auto mesh = LoadPly(path);
    ASSERT_FALSE(mesh.ok()) << c.message;
    EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument) << c.message;
    EXPECT_THAT(std::string(mesh.status().message()), HasSubstr(path));
    EXPECT_THAT(std::string(mesh.status().message()), HasSubstr(c.message));
  }
}

TriangleMesh Tetrahedron() {
  TriangleMesh m;
  m.vertices_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.AddTriangle(0, 2, 1, 1);
  m.AddTriangle(0, 1, 3, 2);
  m.AddTriangle(0, 3, 2, 3);
  m.AddTriangle(1, 2, 3, 42);
  return m;
}

TEST(MeshWriteTest, PlyAndObjRoundTrip) {
  const TriangleMesh m = Tetrahedron();
  EXPECT_NEAR(m.SignedVolume(), 1.0 / 6.0, 1e-12);
  for (const std::string ext : {"ply", "obj"}) {
    const std::string path = ::testing::TempDir() + "/tetra." + ext;
    const absl::Status s = ext == "ply" ? WritePly(m, path) : WriteObj(m, path);
    ASSERT_TRUE(s.ok()) << s;
    auto back = LoadMesh(path);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->triangles, m.triangles) << ext;
    EXPECT_EQ(back->material_ids, m.material_ids) << ext;
    ASSERT_EQ(back->num_vertices(), m.num_vertices());
    for (std::size_t i = 0; i < m.num_vertices(); ++i) {
      EXPECT_TRUE(back->vertices_m[i].isApprox(m.vertices_m[i], 1e-6)) << ext;
    }
  }
  TriangleMesh empty;
  EXPECT_EQ(WritePly(empty, ::testing::TempDir() + "/e.ply").code(), absl::StatusCode::kInvalidArgument);
}

TEST(MeshTest, ValidateCatchesBadIndicesAndNaN) {
  TriangleMesh m = Tetrahedron();
  EXPECT_TRUE(m.Validate().ok());
  m.triangles[1][2] = 7;
  EXPECT_THAT(std::string(m.Validate().message()), HasSubstr("face 1 has vertex index 7"));
  m = Tetrahedron();
  m.vertices_m[2].y() = std::nan("");
  EXPECT_THAT(std::string(m.Validate().message()), HasSubstr("vertex 2 has a non-finite coordinate"));
}

TEST(SceneTest, GroundAndBoundsAndPlacement) {
  TriangleMesh m = Tetrahedron();
  for (auto& v : m.vertices_m) v += Eigen::Vector3d(10, 20, 5);
  SceneOptions options;
  options.place_on_ground = true;
  auto scene = MakeScene("tetra", m, options);
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_TRUE(scene->target_bounds.min().isApprox(Eigen::Vector3d(-0.5, -0.5, 0)));
  EXPECT_TRUE(scene->target_bounds.max().isApprox(Eigen::Vector3d(0.5, 0.5, 1)));
  ASSERT_EQ(scene->ground.num_triangles(), 2u);
  for (std::size_t t = 0; t < 2; ++t) {
    EXPECT_TRUE(scene->ground.FaceNormal(t).isApprox(Eigen::Vector3d::UnitZ()));
    EXPECT_EQ(scene->ground.material_ids[t], MaterialId(Material::kGround));
  }
  EXPECT_GT(scene->ground.Bounds().sizes().x(), 100.0);
  EXPECT_FALSE(MakeScene("empty", TriangleMesh()).ok());
}

}  // namespace
}  // namespace predrecon::sim
