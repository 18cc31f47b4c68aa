#include "planner_service/uncovered.h"

#include <gtest/gtest.h>

#include "core/depth_integrator.h"

namespace predrecon::planner {
namespace {

DepthFrame WallFrame(const Eigen::Vector3d& position, double wall_x) {
  DepthFrame f;
  f.camera = PinholeCamera::FromFov(64, 48, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  Pose4 pose;
  pose.position_m = position;
  f.T_W_C = CameraPoseInWorld(pose);
  f.depth_m.assign(f.camera.pixel_count(), static_cast<float>(wall_x - position.x()));
  return f;
}

std::vector<Eigen::Vector3f> Plane(float x, float y0, float y1, float z0, float z1) {
  std::vector<Eigen::Vector3f> pts;
  for (float y = y0; y <= y1; y += 0.1f)
    for (float z = z0; z <= z1; z += 0.1f) pts.emplace_back(x, y, z);
  return pts;
}

TEST(UncoveredTest, ObservedOnceIsUncoveredTwiceIsCoveredPredictionFillsTheRest) {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(-1, -6, 0), Eigen::Vector3d(9, 6, 5));
  auto map = VoxelMap::Create(o).value();
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame({0.05, 0.05, 2.05}, 5.05), &map).ok());
  const UncoveredSurface once = ExtractUncoveredSurface(map, PointCloud3f(), UncoveredOptions());
  EXPECT_GT(once.observed_points, 1000);
  EXPECT_EQ(once.covered_surface_voxels, 0);
  EXPECT_EQ(once.predicted_points, 0);
  for (const auto& p : once.points) EXPECT_GT(p.normal.dot(Eigen::Vector3f(-1, 0, 0)), 0.9f);

  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame({0.05, 2.05, 2.05}, 5.05), &map).ok());
  PointCloud3f prediction;
  auto add = [&](const std::vector<Eigen::Vector3f>& pts) {
    prediction.points_m.insert(prediction.points_m.end(), pts.begin(), pts.end());
  };
  const auto on_wall = Plane(5.05f, -0.5f, 0.5f, 1.5f, 2.5f);   // observed already
  const auto behind = Plane(7.05f, -1.0f, 1.0f, 1.0f, 3.0f);    // unknown space: to cover
  const auto in_free = Plane(2.05f, -0.5f, 0.5f, 1.5f, 2.5f);   // known free: wrong prediction
  const auto ground = Plane(7.05f, -1.0f, 1.0f, 0.0f, 0.1f);    // below the ground margin
  add(on_wall);
  add(behind);
  add(in_free);
  add(ground);
  const UncoveredSurface both = ExtractUncoveredSurface(map, prediction, UncoveredOptions());
  EXPECT_GT(both.covered_surface_voxels, 500);  // seen from both viewpoints
  EXPECT_LT(both.observed_points, once.observed_points);
  int64_t behind_kept = 0;
  for (const auto& p : both.points) {
    if (!p.predicted) continue;
    EXPECT_NEAR(p.position_m.x(), 7.05f, 1e-4f) << "only the unseen plane is left to cover";
    EXPECT_GE(p.position_m.z(), 0.15f);
    EXPECT_GT(p.normal.dot(Eigen::Vector3f(1, 0, 0)), 0.9f) << "away from the prediction's interior";
    ++behind_kept;
  }
  EXPECT_EQ(behind_kept, both.predicted_points);
  EXPECT_GE(both.predicted_points, static_cast<int64_t>(behind.size()) - 25);  // minus its lowest rows
}

TEST(UncoveredTest, PredictedNormalsAreEstimateNormalsOfAllOfMP) {
  // Normals come only for the points left uncovered, but from neighbours
  // among all of M_P: those of EstimateNormals() on the whole prediction.
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(-1, -6, 0), Eigen::Vector3d(9, 6, 5));
  auto map = VoxelMap::Create(o).value();
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame({0.05, 0.05, 2.05}, 5.05), &map).ok());
  PointCloud3f prediction;
  for (const auto& plane : {Plane(5.05f, -0.5f, 0.5f, 1.5f, 2.5f), Plane(7.05f, -1.0f, 1.0f, 1.0f, 3.0f)})
    prediction.points_m.insert(prediction.points_m.end(), plane.begin(), plane.end());
  for (float y = -1.0f; y <= 1.0f; y += 0.1f) prediction.points_m.emplace_back(6.05f + 0.3f * y, y, 2.0f);
  const UncoveredOptions options;
  const UncoveredSurface out = ExtractUncoveredSurface(map, prediction, options);
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  for (const auto& p : prediction.points_m) centroid += p;
  centroid /= static_cast<float>(prediction.size());
  const auto normals = EstimateNormals(prediction.points_m, options.normal_radius_m, centroid);
  ASSERT_GT(out.predicted_points, 0);
  ASSERT_LT(out.predicted_points, static_cast<int64_t>(prediction.size()));
  std::size_t next = 0;
  for (const auto& p : out.points) {
    if (!p.predicted) continue;
    while (next < prediction.size() && prediction.points_m[next] != p.position_m) ++next;
    ASSERT_LT(next, prediction.size());
    EXPECT_EQ(p.normal, normals[next]);
  }
}

TEST(UncoveredTest, NormalsOfASphereFaceOutward) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 2000; ++i) {
    const double t = std::acos(1 - 2 * (i + 0.5) / 2000), ph = M_PI * (1 + std::sqrt(5.0)) * i;
    pts.emplace_back(3 * std::sin(t) * std::cos(ph), 3 * std::sin(t) * std::sin(ph), 3 * std::cos(t));
  }
  const auto normals = EstimateNormals(pts, 0.6, Eigen::Vector3f::Zero());
  for (std::size_t i = 0; i < pts.size(); ++i) EXPECT_GT(normals[i].dot(pts[i].normalized()), 0.95f);
}

// A prediction of a box behind an observed wall (x = 5.05): its front face
// 0.5 m inside the wall, its back face 3 m behind, a floor facing the ground.
TEST(UncoveredTest, DropsPredictionBehindTheObservedSurfaceAndFacingTheGround) {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(-1, -6, 0), Eigen::Vector3d(10, 6, 5));
  auto map = VoxelMap::Create(o).value();
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame({0.05, 0.05, 2.05}, 5.05), &map).ok());
  PointCloud3f prediction;
  auto add = [&](const std::vector<Eigen::Vector3f>& pts) {
    prediction.points_m.insert(prediction.points_m.end(), pts.begin(), pts.end());
  };
  add(Plane(5.55f, -1.0f, 1.0f, 1.5f, 3.0f));  // inside the wall the camera saw
  add(Plane(8.05f, -1.0f, 1.0f, 1.5f, 3.0f));  // the unseen back: to cover
  std::vector<Eigen::Vector3f> floor;
  for (float x = 6.25f; x <= 7.35f; x += 0.1f)  // beyond the faces' normal radius
    for (float y = -1.0f; y <= 1.0f; y += 0.1f) floor.emplace_back(x, y, 1.2f);
  add(floor);  // faces the ground

  UncoveredOptions keep_all;
  keep_all.hidden_radius_m = 0.0;
  const UncoveredSurface all = ExtractUncoveredSurface(map, prediction, keep_all);
  EXPECT_EQ(all.hidden_points, 0);
  EXPECT_EQ(all.unviewable_points, 0);

  UncoveredOptions filtered;
  filtered.min_normal_z = -0.9;
  const UncoveredSurface kept = ExtractUncoveredSurface(map, prediction, filtered);
  EXPECT_GT(kept.hidden_points, 200) << "the front face lies behind the wall";
  EXPECT_GT(kept.unviewable_points, 150) << "the floor faces the ground";
  int64_t back = 0;
  for (const auto& p : kept.points) {
    if (!p.predicted) continue;
    EXPECT_GT(p.position_m.x(), 7.9f) << "only the unseen back face is left at " << p.position_m.transpose();
    back += p.position_m.x() > 7.9f ? 1 : 0;
  }
  EXPECT_GT(back, 200);
  EXPECT_EQ(kept.predicted_points + kept.hidden_points + kept.unviewable_points, all.predicted_points);
}

}  // namespace
}  // namespace predrecon::planner
