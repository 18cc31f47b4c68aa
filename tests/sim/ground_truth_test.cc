// Tests of sim/ground_truth.h: counts, determinism, points on the mesh, and
// the exterior filter.
#include "sim/ground_truth.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/building_generator.h"

namespace predrecon::sim {
namespace {

// Distance from p to triangle t of `m` (closest point by projection and
// edge clamping).
double DistanceToTriangle(const TriangleMesh& m, std::size_t t, const Eigen::Vector3d& p) {
  const Eigen::Vector3d a = m.vertices_m[m.triangles[t][0]], b = m.vertices_m[m.triangles[t][1]],
                        c = m.vertices_m[m.triangles[t][2]];
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  const Eigen::Vector3d q = p - n.dot(p - a) * n;
  auto inside = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& y) { return (y - x).cross(q - x).dot(n) >= -1e-9; };
  if (inside(a, b) && inside(b, c) && inside(c, a)) return (p - q).norm();
  auto seg = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& y) {
    const double s = std::clamp((p - x).dot(y - x) / (y - x).squaredNorm(), 0.0, 1.0);
    return (p - (x + s * (y - x))).norm();
  };
  return std::min({seg(a, b), seg(b, c), seg(c, a)});
}

double DistanceToMesh(const TriangleMesh& m, const Eigen::Vector3d& p) {
  double best = 1e30;
  for (std::size_t t = 0; t < m.num_triangles(); ++t) best = std::min(best, DistanceToTriangle(m, t, p));
  return best;
}

TEST(GroundTruthTest, CountsDensityDeterminismAndPointsOnTheMesh) {
  auto scene = BuiltInScene("box_house");
  ASSERT_TRUE(scene.ok());
  const TriangleMesh& mesh = scene->target;
  SurfaceSamplingOptions options;
  options.count = 500;
  options.seed = 3;
  auto a = SampleSurface(mesh, options);
  auto b = SampleSurface(mesh, options);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), 500u);
  ASSERT_EQ(a->normals.size(), 500u);
  EXPECT_EQ(a->points_m, b->points_m);
  options.seed = 4;
  EXPECT_NE(SampleSurface(mesh, options)->points_m, a->points_m);
  for (std::size_t i = 0; i < a->size(); i += 5) {
    EXPECT_LT(DistanceToMesh(mesh, a->points_m[i].cast<double>()), 1e-5) << i;
    EXPECT_NEAR(a->normals[i].norm(), 1.0f, 1e-5f);
  }
  SurfaceSamplingOptions density;
  density.points_per_m2 = 20;
  auto d = SampleSurface(mesh, density);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(static_cast<double>(d->size()), std::round(mesh.SurfaceArea() * 20));
}

TEST(GroundTruthTest, AreaWeighted) {
  // Two squares, 1 m^2 and 9 m^2, far apart: about 10% and 90% of the points.
  TriangleMesh m;
  m.vertices_m = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {10, 0, 0}, {13, 0, 0}, {13, 3, 0}, {10, 3, 0}};
  m.AddTriangle(0, 1, 2, 0);
  m.AddTriangle(0, 2, 3, 0);
  m.AddTriangle(4, 5, 6, 0);
  m.AddTriangle(4, 6, 7, 0);
  SurfaceSamplingOptions options;
  options.count = 20000;
  auto cloud = SampleSurface(m, options);
  ASSERT_TRUE(cloud.ok());
  int small = 0;
  double mean_x_big = 0;
  for (const auto& p : cloud->points_m) {
    if (p.x() < 5) {
      ++small;
    } else {
      mean_x_big += p.x();
    }
  }
  EXPECT_NEAR(small / 20000.0, 0.1, 0.01);
  EXPECT_NEAR(mean_x_big / (20000 - small), 11.5, 0.05);  // uniform within the square too
}

TEST(GroundTruthTest, ExteriorSamplesDropHiddenFaces) {
  auto scene = BuiltInScene("palace");
  ASSERT_TRUE(scene.ok());
  auto world = Renderer::Create(*scene);
  ASSERT_TRUE(world.ok());
  SurfaceSamplingOptions options;
  options.count = 3000;
  options.seed = 1;
  auto all = SampleSurface(scene->target, options);
  auto exterior = SampleExteriorSurface(*world, scene->target, options);
  ASSERT_TRUE(all.ok() && exterior.ok()) << exterior.status();
  ASSERT_EQ(exterior->size(), 3000u);
  int hidden = 0;
  for (std::size_t i = 0; i < all->size(); ++i) {
    if (!IsExteriorSurfacePoint(*world, all->points_m[i].cast<double>(), all->normals[i].cast<double>())) ++hidden;
  }
  // The generator's parts overlap: a good share of all faces is hidden,
  // yet most of the surface is exterior.
  EXPECT_GT(hidden, 150);
  EXPECT_LT(hidden, 2000);
  // Exterior points see open space along their normal: nothing within 5 cm.
  for (std::size_t i = 0; i < exterior->size(); i += 3) {
    const Eigen::Vector3d p = exterior->points_m[i].cast<double>();
    const Eigen::Vector3d n = exterior->normals[i].cast<double>();
    EXPECT_GT(p.z(), 0.0);
    const auto hit = world->Raycast(p + 0.01 * n, n, 1e4);
    EXPECT_TRUE(!hit || !hit->back_face || hit->distance_m > 0.05) << i;
  }
  // The bottom faces stand on the ground: hidden.
  EXPECT_FALSE(IsExteriorSurfacePoint(*world, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, -1)));
  // A point on the palace's front wall face, seen from the front: exterior;
  // the same point seen as the back face of the wall's interior: hidden.
  const double front_y = scene->target_bounds.min().y();
  std::optional<RayHit> wall;
  for (double x = -10; x < 10 && !(wall && wall->material_id == MaterialId(Material::kWall)); x += 0.37) {
    wall = world->Raycast(Eigen::Vector3d(x, front_y - 5, 1.5), Eigen::Vector3d(0, 1, 0), 50);
  }
  ASSERT_TRUE(wall.has_value() && wall->material_id == MaterialId(Material::kWall));
  EXPECT_TRUE(IsExteriorSurfacePoint(*world, wall->point_W, wall->normal_W));
  EXPECT_FALSE(IsExteriorSurfacePoint(*world, wall->point_W, -wall->normal_W));
}

// The palace's storeys are closed boxes: their floors and ceilings pass the
// ray test of IsExteriorSurfacePoint, yet no camera outside sees them. With
// outside_views they are left out.
TEST(GroundTruthTest, ExteriorSamplesAreVisibleFromOutside) {
  auto scene = BuiltInScene("palace");
  ASSERT_TRUE(scene.ok());
  auto world = Renderer::Create(*scene);
  ASSERT_TRUE(world.ok());
  // An independent, denser set of outside viewpoints to check against.
  const std::vector<Eigen::Vector3d> check = OutsideViewpoints(scene->target_bounds, 500);
  ASSERT_EQ(check.size(), 500u);
  for (const auto& v : check) EXPECT_FALSE(scene->target_bounds.contains(v));
  auto invisible_share = [&](const PointCloud3f& cloud) {
    int invisible = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      invisible += !IsVisibleFromOutside(*world, cloud.points_m[i].cast<double>(), cloud.normals[i].cast<double>(), check);
    }
    return static_cast<double>(invisible) / cloud.size();
  };
  SurfaceSamplingOptions options;
  options.points_per_m2 = 2.0;
  options.seed = 3;
  options.outside_views = 0;
  auto ray_test_only = SampleExteriorSurface(*world, scene->target, options);
  options.outside_views = 160;
  auto visible = SampleExteriorSurface(*world, scene->target, options);
  ASSERT_TRUE(ray_test_only.ok() && visible.ok());
  EXPECT_GT(invisible_share(*ray_test_only), 0.3) << "the storeys' floors and ceilings";
  EXPECT_LT(invisible_share(*visible), 0.01);
  EXPECT_GT(visible->size(), ray_test_only->size() / 3);
}

TEST(GroundTruthTest, RejectsBadOptions) {
  auto scene = BuiltInScene("box_house");
  SurfaceSamplingOptions options;
  options.points_per_m2 = 0;
  EXPECT_EQ(SampleSurface(scene->target, options).status().code(), absl::StatusCode::kInvalidArgument);
  options = SurfaceSamplingOptions();
  options.count = -1;
  EXPECT_FALSE(SampleSurface(scene->target, options).ok());
  EXPECT_FALSE(SampleSurface(TriangleMesh(), SurfaceSamplingOptions()).ok());
}

}  // namespace
}  // namespace predrecon::sim
