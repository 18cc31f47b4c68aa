// Tests of sim/building_generator.h: determinism, variety, closed and
// outward-facing meshes, sizes of the benchmark scenes.
#include "sim/building_generator.h"

#include <map>
#include <set>
#include <utility>

#include <gtest/gtest.h>

#include "sim/renderer.h"

namespace predrecon::sim {
namespace {

bool SameMesh(const TriangleMesh& a, const TriangleMesh& b) {
  return a.vertices_m == b.vertices_m && a.triangles == b.triangles && a.material_ids == b.material_ids;
}

// Every directed edge (a, b) is matched by an edge (b, a): each part is
// closed and consistently wound.
void ExpectClosedAndConsistent(const TriangleMesh& m, const std::string& what) {
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : m.triangles) {
    for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
  }
  int unmatched = 0;
  for (const auto& [e, n] : edges) {
    auto it = edges.find({e.second, e.first});
    if (it == edges.end() || it->second != n) ++unmatched;
  }
  EXPECT_EQ(unmatched, 0) << what;
  EXPECT_GT(m.SignedVolume(), 0.0) << what;
}

// Rays from far outside towards the centre first hit a face whose normal
// points back at the ray's origin.
void ExpectOutwardFromOutside(const Scene& scene) {
  auto renderer = Renderer::Create(scene);
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const Eigen::Vector3d c = scene.target_bounds.center();
  const double r = scene.target_bounds.diagonal().norm();
  int hits = 0;
  for (int i = 0; i < 200; ++i) {
    // Directions over the upper hemisphere (the ground blocks the lower).
    const double az = 2.0 * M_PI * i / 200.0 * 7.0, el = 0.05 + 1.4 * (i % 20) / 20.0;
    const Eigen::Vector3d origin = c + 2.0 * r * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                                 std::cos(el) * std::sin(az), std::sin(el));
    const Eigen::Vector3d target = c + Eigen::Vector3d(0.3 * std::sin(i), 0.3 * std::cos(i), 0.0);
    const auto hit = renderer->Raycast(origin, target - origin, 4.0 * r);
    if (!hit || hit->is_ground) continue;
    ++hits;
    EXPECT_FALSE(hit->back_face) << scene.name << " ray " << i << " hit triangle " << hit->triangle_index
                                 << " from behind";
  }
  EXPECT_GT(hits, 60) << scene.name;
}

TEST(BuildingGeneratorTest, SameSeedSameMeshDifferentSeedDifferentMesh) {
  auto a = GenerateBuilding(RandomBuildingSpec(7));
  auto b = GenerateBuilding(RandomBuildingSpec(7));
  auto c = GenerateBuilding(RandomBuildingSpec(8));
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_TRUE(SameMesh(*a, *b));
  EXPECT_FALSE(SameMesh(*a, *c));
}

TEST(BuildingGeneratorTest, RandomSpecsAreValidVariedAndInRange) {
  std::set<int> footprints, roofs;
  for (uint64_t seed = 0; seed < 60; ++seed) {
    const BuildingSpec spec = RandomBuildingSpec(seed);
    ASSERT_TRUE(spec.Validate().ok()) << "seed " << seed << ": " << spec.Validate();
    footprints.insert(static_cast<int>(spec.footprint));
    roofs.insert(static_cast<int>(spec.roof));
    auto mesh = GenerateBuilding(spec);
    ASSERT_TRUE(mesh.ok()) << mesh.status();
    const Eigen::Vector3d size = mesh->Bounds().sizes();
    EXPECT_GE(size.maxCoeff(), 6.0) << "seed " << seed;
    EXPECT_LE(size.maxCoeff(), 40.0) << "seed " << seed;
    EXPECT_NEAR(mesh->Bounds().min().z(), 0.0, 1e-9) << "seed " << seed;
    EXPECT_NEAR(mesh->Bounds().center().x(), 0.0, 1e-9);
    EXPECT_NEAR(mesh->Bounds().center().y(), 0.0, 1e-9);
    ExpectClosedAndConsistent(*mesh, "seed " + std::to_string(seed));
  }
  EXPECT_EQ(footprints.size(), 5u);
  EXPECT_EQ(roofs.size(), 5u);
}

TEST(BuildingGeneratorTest, BuiltInScenesHaveTheirSizesAndAllMaterials) {
  struct Expected {
    std::string name;
    Eigen::Vector3d size, tolerance;
  };
  const Expected expected[] = {{"box_house", {6, 5, 5}, {0.6, 0.6, 0.6}},
                               {"palace", {25, 15, 14}, {1.5, 1.5, 1.5}},
                               {"village_house", {14, 11, 12}, {1.2, 1.2, 1.2}}};
  ASSERT_EQ(BuiltInSceneNames().size(), 3u);
  for (const auto& e : expected) {
    auto scene = BuiltInScene(e.name);
    ASSERT_TRUE(scene.ok()) << scene.status();
    const Eigen::Vector3d size = scene->target_bounds.sizes();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(size[k], e.size[k], e.tolerance[k]) << e.name << " axis " << k;
    std::set<uint16_t> materials(scene->target.material_ids.begin(), scene->target.material_ids.end());
    for (Material m : {Material::kWall, Material::kRoof, Material::kWindow, Material::kDoor, Material::kTrim}) {
      EXPECT_TRUE(materials.count(MaterialId(m))) << e.name << " lacks " << MaterialName(MaterialId(m));
    }
    ExpectClosedAndConsistent(scene->target, e.name);
    ExpectOutwardFromOutside(*scene);
  }
  EXPECT_EQ(BuiltInScene("cathedral").status().code(), absl::StatusCode::kNotFound);
}

TEST(BuildingGeneratorTest, RandomBuildingsFaceOutwards) {
  for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    auto scene = RandomScene(seed);
    ASSERT_TRUE(scene.ok()) << scene.status();
    ExpectOutwardFromOutside(*scene);
  }
}

TEST(BuildingGeneratorTest, ValidateNamesTheProblem) {
  BuildingSpec spec;
  EXPECT_TRUE(spec.Validate().ok());
  spec.storeys = 0;
  EXPECT_EQ(spec.Validate().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(spec.Validate().message().find("storeys"), absl::string_view::npos);
  spec = BuildingSpec();
  spec.footprint = Footprint::kCourtyard;
  spec.length_m = spec.width_m = 10;
  spec.wing_width_m = 6;
  EXPECT_NE(spec.Validate().message().find("wing_width_m"), absl::string_view::npos);
  EXPECT_FALSE(GenerateBuilding(spec).ok());
}

}  // namespace
}  // namespace predrecon::sim
