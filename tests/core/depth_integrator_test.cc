// The frustum sweep against the plain ray walk, on rendered frames of the
// palace: the same map, voxel for voxel.
#include "core/depth_integrator.h"

#include <cstdio>

#include <gtest/gtest.h>

#include "sim/building_generator.h"
#include "sim/renderer.h"

namespace predrecon {
namespace {

struct Comparison {
  int64_t known = 0, differ = 0;
};

Comparison Compare(const VoxelMap& a, const VoxelMap& b) {
  Comparison c;
  for (int z = 0; z < a.dims_vox().z(); ++z)
    for (int y = 0; y < a.dims_vox().y(); ++y)
      for (int x = 0; x < a.dims_vox().x(); ++x) {
        const Eigen::Vector3i v(x, y, z);
        const VoxelState sa = a.State(v), sb = b.State(v);
        if (sa == VoxelState::kUnknown && sb == VoxelState::kUnknown) continue;
        ++c.known;
        if (sa != sb || a.LogOdds(v) != b.LogOdds(v)) ++c.differ;
      }
  return c;
}

TEST(DepthIntegratorTest, FrustumSweepEqualsRayWalk) {
  auto scene = sim::BuiltInScene("village_house");
  ASSERT_TRUE(scene.ok()) << scene.status();
  auto renderer = sim::Renderer::Create(*scene);
  ASSERT_TRUE(renderer.ok());
  VoxelMapOptions options;
  options.bounds_m = Bounds3d(Eigen::Vector3d(-12, -12, 0), Eigen::Vector3d(12, 12, 10));
  auto sweep_map = VoxelMap::Create(options);
  auto walk_map = VoxelMap::Create(options);
  ASSERT_TRUE(sweep_map.ok() && walk_map.ok());
  DepthIntegratorOptions walk_options;
  walk_options.method = DepthIntegratorOptions::Method::kRayWalk;
  DepthIntegrator sweep, walk(walk_options);
  const PinholeCamera camera = PinholeCamera::FromFov(160, 120, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  // Views from several sides and heights, some looking past the house into the sky.
  const double poses[][4] = {{-11, 0, 3, 0.0}, {-10, -7, 5, 0.6}, {0, -11.5, 2, 1.57}, {9, -9, 8, 2.4},
                             {11, 2, 4, 3.1},  {3, 10, 6, -1.4},  {-9, 9, 1.5, -0.8}};
  for (const auto& p : poses) {
    Pose4 pose;
    pose.position_m = {p[0], p[1], p[2]};
    pose.yaw_rad = p[3];
    auto frame = renderer->RenderDepth(camera, CameraPoseInWorld(pose, -0.2));
    ASSERT_TRUE(frame.ok());
    for (int repeat = 0; repeat < 3; ++repeat) {
      IntegrationResult a, b;
      ASSERT_TRUE(sweep.Integrate(*frame, &*sweep_map, &a).ok());
      ASSERT_TRUE(walk.Integrate(*frame, &*walk_map, &b).ok());
      EXPECT_EQ(a.newly_occupied.size(), b.newly_occupied.size());
    }
  }
  const Comparison c = Compare(*sweep_map, *walk_map);
  std::printf("sweep vs walk: %ld known voxels, %ld differ\n", static_cast<long>(c.known), static_cast<long>(c.differ));
  EXPECT_GT(c.known, 100000);
  // Rays that graze a voxel's edge may go either way (the walk steps with
  // rounded floats, the sweep clips exactly): at most 1 in 10,000 voxels
  // (here 19 of 862,420 differ).
  EXPECT_LE(c.differ, c.known / 10000);
  EXPECT_EQ(sweep_map->occupied_count(), walk_map->occupied_count());
}


// One-pixel depth frames: a single ray from `from` along `dir` (unit), ending `depth` away.
DepthFrame OneRay(const Eigen::Vector3d& from, const Eigen::Matrix3d& R_W_C, double depth) {
  DepthFrame f;
  f.camera = PinholeCamera::FromFov(1, 1, 0.01, 0.01, 0.05, 11.0);
  f.T_W_C = Eigen::Isometry3d::Identity();
  f.T_W_C.linear() = R_W_C;
  f.T_W_C.translation() = from;
  f.depth_m = {static_cast<float>(depth)};
  return f;
}

// A surface that fills 80 % of a voxel (the face of a parapet at x = 1.08 in
// the voxel [1.0, 1.1]^3) is not erased by rays grazing down through the air
// beside it; a ray through the voxel's core still carves it.
TEST(DepthIntegratorTest, GrazingRaysDoNotEraseASurfaceThatFillsMostOfAVoxel) {
  Eigen::Matrix3d look_minus_x, look_down;
  look_minus_x << 0, 0, -1, 1, 0, 0, 0, -1, 0;  // columns: camera x, y, z (forward) in the world
  look_down << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  for (auto method : {DepthIntegratorOptions::Method::kFrustumSweep, DepthIntegratorOptions::Method::kRayWalk}) {
    VoxelMapOptions options;
    options.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, 2, 4));
    auto map = VoxelMap::Create(options);
    ASSERT_TRUE(map.ok());
    DepthIntegratorOptions io;
    io.method = method;
    DepthIntegrator integrator(io);
    const Eigen::Vector3i face(10, 10, 10);
    // Seen from the front three times: occupied.
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(integrator.Integrate(OneRay({3.0, 1.05, 1.05}, look_minus_x, 1.92), &*map).ok());
    }
    ASSERT_EQ(map->State(face), VoxelState::kOccupied);
    // Five rays straight down through the 2 cm of air in front of the face, to the ground.
    for (int k = 0; k < 5; ++k) {
      ASSERT_TRUE(integrator.Integrate(OneRay({1.095, 1.05, 3.0}, look_down, 2.9), &*map).ok());
    }
    EXPECT_EQ(map->State(face), VoxelState::kOccupied) << "method " << static_cast<int>(method);
    EXPECT_EQ(map->State(Eigen::Vector3i(10, 10, 20)), VoxelState::kFree);  // the air above was carved
    // Rays through the core (where the wall would stop them) do carve it.
    for (int k = 0; k < 5; ++k) {
      ASSERT_TRUE(integrator.Integrate(OneRay({1.05, 1.05, 3.0}, look_down, 2.9), &*map).ok());
    }
    EXPECT_EQ(map->State(face), VoxelState::kFree) << "method " << static_cast<int>(method);
  }
}

}  // namespace
}  // namespace predrecon
