#include "core/voxel_map.h"

#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/depth_integrator.h"
#include "core/snapshot_codec.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;

VoxelMapOptions SmallOptions() {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(-1, -6, 0), Eigen::Vector3d(9, 6, 5));
  return o;
}

// A depth frame of a wall x = wall_x seen by a level camera at `pose`
// (yaw 0 looks along +x, so every pixel's z-depth is wall_x - x).
DepthFrame WallFrame(const Pose4& pose, double wall_x) {
  DepthFrame f;
  f.camera = PinholeCamera::FromFov(64, 48, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  f.T_W_C = CameraPoseInWorld(pose);
  f.depth_m.assign(f.camera.pixel_count(), static_cast<float>(wall_x - pose.position_m.x()));
  return f;
}

Pose4 At(double x, double y, double z, double yaw = 0) {
  Pose4 p;
  p.position_m = {x, y, z};
  p.yaw_rad = yaw;
  return p;
}

TEST(VoxelMapTest, OptionsValidate) {
  EXPECT_TRUE(VoxelMapOptions().Validate().ok());
  VoxelMapOptions o;
  o.resolution_m = 0;
  EXPECT_THAT(std::string(VoxelMap::Create(o).status().message()), HasSubstr("resolution_m"));
  o = VoxelMapOptions();
  o.p_occupied = 0.95;  // above the clamp: nothing could ever be occupied
  EXPECT_FALSE(o.Validate().ok());
  o = VoxelMapOptions();
  o.block_size_vox = 6;
  EXPECT_FALSE(o.Validate().ok());
}

TEST(VoxelMapTest, PaperMapGeometry) {
  auto map = VoxelMap::Create(VoxelMapOptions());
  ASSERT_TRUE(map.ok());
  EXPECT_EQ(map->dims_vox(), Eigen::Vector3i(450, 450, 230));
  EXPECT_EQ(map->allocated_blocks(), 0);
  EXPECT_EQ(map->State(Eigen::Vector3d(0, 0, 1)), VoxelState::kUnknown);
  EXPECT_EQ(map->VoxelIndex(Eigen::Vector3d(-22.45, -22.5, 0.05)), Eigen::Vector3i(0, 0, 0));
  EXPECT_TRUE(map->VoxelCenter(Eigen::Vector3i(1, 2, 3)).isApprox(Eigen::Vector3d(-22.35, -22.25, 0.35)));
}

TEST(VoxelMapTest, LogOddsNeedsThreeHitsToOccupyAndTwoMissesToFree) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  const Eigen::Vector3i v(5, 5, 5);
  VoxelState before, after;
  map->Update(v, true, &before, &after);
  EXPECT_EQ(before, VoxelState::kUnknown);
  EXPECT_EQ(after, VoxelState::kFree);  // p = 0.65 < 0.80
  map->Update(v, true, &before, &after);
  EXPECT_EQ(after, VoxelState::kFree);  // p = 0.78
  map->Update(v, true, &before, &after);
  EXPECT_EQ(after, VoxelState::kOccupied);
  EXPECT_EQ(map->occupied_count(), 1);
  for (int i = 0; i < 10; ++i) map->Update(v, true, &before, &after);
  EXPECT_NEAR(map->LogOdds(v), std::log(0.9 / 0.1), 1e-5);  // clamped at 0.90
  map->Update(v, false, &before, &after);
  EXPECT_EQ(after, VoxelState::kOccupied);
  map->Update(v, false, &before, &after);
  EXPECT_EQ(after, VoxelState::kFree);
  EXPECT_EQ(map->occupied_count(), 0);
}

TEST(VoxelMapTest, IntegratingAWallMarksOccupiedFreeAndUnknown) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  const Pose4 pose = At(0.05, 0.05, 2.05);
  IntegrationResult result;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame(pose, 5.05), &*map, &result).ok());
  EXPECT_EQ(result.rays, 64 * 48);
  EXPECT_GT(result.newly_occupied.size(), 0u);  // the third frame occupies the wall
  EXPECT_EQ(map->State(Eigen::Vector3d(5.05, 0.05, 2.05)), VoxelState::kOccupied);
  EXPECT_EQ(map->State(Eigen::Vector3d(3.0, 0.05, 2.05)), VoxelState::kFree);
  EXPECT_EQ(map->State(Eigen::Vector3d(0.5, 0.05, 2.05)), VoxelState::kFree);
  EXPECT_EQ(map->State(Eigen::Vector3d(6.0, 0.05, 2.05)), VoxelState::kUnknown);  // behind the wall
  EXPECT_EQ(map->State(Eigen::Vector3d(3.0, 4.0, 2.05)), VoxelState::kUnknown);   // outside the view
  // Every occupied voxel is on the wall, and the wall within the view is covered:
  // 5 m away the view spans 2 * 5 * tan(30 deg) = 5.77 m by 2 * 5 * tan(23.4 deg) = 4.33 m.
  for (const Eigen::Vector3i& v : map->OccupiedVoxels()) EXPECT_NEAR(map->VoxelCenter(v).x(), 5.05, 1e-9);
  EXPECT_GT(map->State(Eigen::Vector3d(5.05, 2.7, 2.05)), VoxelState::kUnknown);
  EXPECT_GT(map->State(Eigen::Vector3d(5.05, 0.05, 4.1)), VoxelState::kUnknown);
  EXPECT_EQ(map->State(Eigen::Vector3d(5.05, 3.2, 2.05)), VoxelState::kUnknown);
  // The wall's normal points back at the camera.
  const Eigen::Vector3f n = map->SurfaceNormal(map->VoxelIndex(Eigen::Vector3d(5.05, 0.05, 2.05)));
  EXPECT_GT(n.dot(Eigen::Vector3f(-1, 0, 0)), 0.95f);
}

TEST(VoxelMapTest, NoReturnCarvesFreeSpaceToMaxRayLength) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegratorOptions options;
  options.max_ray_length_m = 4.0;
  DepthIntegrator integrator(options);
  DepthFrame f = WallFrame(At(0.05, 0.05, 2.05), 5.05);
  std::fill(f.depth_m.begin(), f.depth_m.end(), 0.0f);
  ASSERT_TRUE(integrator.Integrate(f, &*map).ok());
  EXPECT_EQ(map->State(Eigen::Vector3d(3.5, 0.05, 2.05)), VoxelState::kFree);
  EXPECT_EQ(map->State(Eigen::Vector3d(4.5, 0.05, 2.05)), VoxelState::kUnknown);
  EXPECT_EQ(map->occupied_count(), 0);
}

TEST(VoxelMapTest, DistinctViewpointsAreCounted) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  const Eigen::Vector3i target = map->VoxelIndex(Eigen::Vector3d(5.05, 0.05, 2.05));
  // One viewpoint, three frames: one observation.
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 0.05, 2.05), 5.05), &*map).ok());
  EXPECT_EQ(map->ObservationCount(target), 1);
  // A few centimetres away: still the same viewpoint.
  ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.15, 0.1, 2.05), 5.05), &*map).ok());
  EXPECT_EQ(map->ObservationCount(target), 1);
  // Two metres to the side (22 deg apart as seen from the wall): a second viewpoint.
  ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 2.05, 2.05), 5.05), &*map).ok());
  EXPECT_EQ(map->ObservationCount(target), 2);
  EXPECT_EQ(map->ObservationCount(map->VoxelIndex(Eigen::Vector3d(3.0, 0.05, 2.05))), 0);  // free voxel
}

TEST(VoxelMapTest, IntegrateRejectsAWrongSizedFrame) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthFrame f = WallFrame(At(0, 0, 2), 5);
  f.depth_m.pop_back();
  EXPECT_EQ(DepthIntegrator().Integrate(f, &*map).code(), absl::StatusCode::kInvalidArgument);
}

TEST(VoxelMapTest, RaysFromOutsideTheMapAreClipped) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  std::vector<Eigen::Vector3f> points = {{5.05f, 0.05f, 2.05f}};
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.IntegratePoints(points, Eigen::Vector3d(-3, 0.05, 2.05), &*map).ok());
  EXPECT_EQ(map->State(Eigen::Vector3d(5.05, 0.05, 2.05)), VoxelState::kOccupied);
  EXPECT_EQ(map->State(Eigen::Vector3d(-0.95, 0.05, 2.05)), VoxelState::kFree);
}

TEST(VoxelMapTest, SnapshotRoundTripIsExact) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 0.05, 2.05), 5.05), &*map).ok());
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 2.05, 2.05, 0.2), 5.05), &*map).ok());
  }
  auto snapshot = EncodeSnapshot(map->ToSnapshotContent());
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  EXPECT_EQ(snapshot->map_version(), map->version());
  auto content = DecodeSnapshot(*snapshot);
  ASSERT_TRUE(content.ok()) << content.status();
  auto back = VoxelMap::FromSnapshotContent(*content, SmallOptions());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->dims_vox(), map->dims_vox());
  EXPECT_EQ(back->occupied_count(), map->occupied_count());
  int64_t compared = 0;
  for (int z = 0; z < map->dims_vox().z(); ++z) {
    for (int y = 0; y < map->dims_vox().y(); ++y) {
      for (int x = 0; x < map->dims_vox().x(); ++x) {
        const Eigen::Vector3i v(x, y, z);
        ASSERT_EQ(back->State(v), map->State(v)) << v.transpose();
        ASSERT_EQ(back->ObservationCount(v), map->ObservationCount(v)) << v.transpose();
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, int64_t{100} * 120 * 50);
  EXPECT_EQ(EncodeSnapshot(back->ToSnapshotContent())->payload(), snapshot->payload());
}

TEST(VoxelMapTest, ChangedBlocksPutIntoTheLastSnapshotGiveTheMapNow) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;  // several threads on a multi-core machine
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 0.05, 2.05), 5.05), &*map).ok());
  uint64_t mark = 0;
  SnapshotContent whole = map->ChangedBlocksContent(0, &mark);
  EXPECT_EQ(EncodeSnapshot(whole)->payload(), EncodeSnapshot(map->ToSnapshotContent())->payload());
  auto receiver = VoxelMap::FromSnapshotContent(whole);  // what a planner holds
  ASSERT_TRUE(receiver.ok());

  for (int round = 0; round < 3; ++round) {
    for (int i = 0; i < 2; ++i) {
      ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 3.05 - round, 3.05, 0.3), 6.05), &*map).ok());
      ASSERT_TRUE(integrator.Integrate(WallFrame(At(1.05 + round, -2.05, 1.55, -0.2), 5.05), &*map).ok());
    }
    uint64_t next = 0;
    SnapshotContent delta = map->ChangedBlocksContent(mark, &next);
    EXPECT_GT(next, mark);
    ASSERT_GT(delta.blocks.size(), 0u);
    EXPECT_LT(delta.blocks.size(), static_cast<std::size_t>(map->allocated_blocks())) << round;
    delta.base = SnapshotKey{whole.map_version, 1};
    ASSERT_TRUE(ApplySnapshotDelta(delta, &whole).ok());
    const std::string now = EncodeSnapshot(map->ToSnapshotContent())->payload();
    ASSERT_EQ(EncodeSnapshot(whole)->payload(), now) << round;
    ASSERT_TRUE(receiver->ApplySnapshotDelta(delta)) << round;
    EXPECT_EQ(EncodeSnapshot(receiver->ToSnapshotContent())->payload(), now) << round;
    EXPECT_EQ(receiver->occupied_count(), map->occupied_count());
    EXPECT_EQ(receiver->version(), map->version());
    // The same delta again: the receiver is past its base now.
    EXPECT_FALSE(receiver->ApplySnapshotDelta(delta));
    mark = next;
  }

  // Nothing changed: no block. A new viewpoint of one surface voxel (its
  // count) or a voxel's state by Update: that voxel's block alone.
  uint64_t next = 0;
  EXPECT_TRUE(map->ChangedBlocksContent(mark, &next).blocks.empty());
  mark = next;
  const Eigen::Vector3i surface = map->OccupiedVoxels().front();
  const int count = map->ObservationCount(surface);
  ASSERT_GT(map->AddObservation(surface, Eigen::Vector3f(-0.9f, 5.9f, 0.2f)), count);
  SnapshotContent one = map->ChangedBlocksContent(mark, &next);
  ASSERT_EQ(one.blocks.size(), 1u);
  EXPECT_EQ(one.blocks[0].index, Eigen::Vector3i(surface / map->block_size()));
  mark = next;
  const Eigen::Vector3i free_voxel = map->VoxelsInState(VoxelState::kFree).back();
  VoxelState before, after;
  for (int k = 0; k < 12 && map->State(free_voxel) == VoxelState::kFree; ++k) map->Update(free_voxel, true, &before, &after);
  ASSERT_EQ(map->State(free_voxel), VoxelState::kOccupied);
  one = map->ChangedBlocksContent(mark, &next);
  ASSERT_EQ(one.blocks.size(), 1u);
  EXPECT_EQ(one.blocks[0].index, Eigen::Vector3i(free_voxel / map->block_size()));

  // A delta is no whole map: refused where one is needed.
  one.base = SnapshotKey{1, 1};
  EXPECT_FALSE(VoxelMap::FromSnapshotContent(one).ok());
  EXPECT_FALSE(receiver->ReloadSnapshotContent(one));
  // Nor does it apply to a map changed since its last load.
  receiver->Update(free_voxel, true, &before, &after);
  one.base = SnapshotKey{receiver->version(), 1};
  EXPECT_FALSE(receiver->ApplySnapshotDelta(one));
}

TEST(VoxelMapTest, ReloadingASnapshotGivesTheMapDecodedAfresh) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 0.05, 2.05), 5.05), &*map).ok());
  auto first = DecodeSnapshot(*EncodeSnapshot(map->ToSnapshotContent()));
  ASSERT_TRUE(first.ok());
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 3.05, 3.05, 0.3), 6.05), &*map).ok());
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(1.05, -2.05, 1.55, -0.2), 5.05), &*map).ok());
  }
  auto second = DecodeSnapshot(*EncodeSnapshot(map->ToSnapshotContent()));
  ASSERT_TRUE(second.ok());
  ASSERT_GT(second->blocks.size(), first->blocks.size());

  auto reloaded = VoxelMap::FromSnapshotContent(*first);
  ASSERT_TRUE(reloaded.ok());
  ASSERT_TRUE(reloaded->ReloadSnapshotContent(*second));
  auto fresh = VoxelMap::FromSnapshotContent(*second);
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ(reloaded->occupied_count(), fresh->occupied_count());
  EXPECT_EQ(reloaded->version(), fresh->version());
  EXPECT_EQ(reloaded->allocated_blocks(), fresh->allocated_blocks());
  int64_t occupied = 0;
  for (int z = 0; z < fresh->dims_vox().z(); ++z)
    for (int y = 0; y < fresh->dims_vox().y(); ++y)
      for (int x = 0; x < fresh->dims_vox().x(); ++x) {
        const Eigen::Vector3i v(x, y, z);
        ASSERT_EQ(reloaded->State(v), fresh->State(v)) << v.transpose();
        ASSERT_EQ(reloaded->LogOdds(v), fresh->LogOdds(v)) << v.transpose();
        ASSERT_EQ(reloaded->ObservationCount(v), fresh->ObservationCount(v)) << v.transpose();
        occupied += fresh->IsOccupied(v);
      }
  EXPECT_GT(occupied, 100);
  EXPECT_EQ(EncodeSnapshot(reloaded->ToSnapshotContent())->payload(),
            EncodeSnapshot(fresh->ToSnapshotContent())->payload());

  // The first snapshot lacks blocks the map now holds: refused, the map as it was.
  EXPECT_FALSE(reloaded->ReloadSnapshotContent(*first));
  EXPECT_EQ(reloaded->occupied_count(), fresh->occupied_count());
  EXPECT_EQ(EncodeSnapshot(reloaded->ToSnapshotContent())->payload(),
            EncodeSnapshot(fresh->ToSnapshotContent())->payload());
  // A map changed since its last load (here by Update) is rewritten whole.
  VoxelState before, after;
  const Eigen::Vector3i was_free = fresh->VoxelsInState(VoxelState::kFree).front();
  for (int k = 0; k < 12; ++k) reloaded->Update(was_free, true, &before, &after);
  ASSERT_EQ(reloaded->State(was_free), VoxelState::kOccupied);
  for (int k = 0; k < 12; ++k) reloaded->Update(fresh->OccupiedVoxels().front(), false, &before, &after);
  // ... and changes that leave every state as it was: a hit on an occupied
  // voxel (its log-odds), a new viewpoint of one (its count).
  const Eigen::Vector3i occupied_voxel = fresh->OccupiedVoxels().back();
  reloaded->Update(occupied_voxel, true, &before, &after);
  reloaded->AddObservation(occupied_voxel, Eigen::Vector3f(-0.9f, -5.9f, 4.9f));
  ASSERT_NE(reloaded->LogOdds(occupied_voxel), fresh->LogOdds(occupied_voxel));
  ASSERT_TRUE(reloaded->ReloadSnapshotContent(*second));
  EXPECT_EQ(reloaded->occupied_count(), fresh->occupied_count());
  EXPECT_EQ(reloaded->LogOdds(occupied_voxel), fresh->LogOdds(occupied_voxel));
  EXPECT_EQ(reloaded->ObservationCount(occupied_voxel), fresh->ObservationCount(occupied_voxel));
  EXPECT_EQ(reloaded->State(was_free), VoxelState::kFree);
  EXPECT_EQ(reloaded->LogOdds(was_free), fresh->LogOdds(was_free));
  EXPECT_EQ(EncodeSnapshot(reloaded->ToSnapshotContent())->payload(),
            EncodeSnapshot(fresh->ToSnapshotContent())->payload());
  // Another grid: refused.
  SnapshotContent other = *second;
  other.geometry.origin_m.x() += 0.1;
  EXPECT_FALSE(reloaded->ReloadSnapshotContent(other));
}

TEST(VoxelMapTest, FrontierVoxelsAreTheFreeVoxelsNextToUnknown) {
  auto map = VoxelMap::Create(SmallOptions());
  ASSERT_TRUE(map.ok());
  DepthIntegrator integrator;
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(0.05, 0.05, 2.05), 5.05), &*map).ok());
    ASSERT_TRUE(integrator.Integrate(WallFrame(At(-0.95, 2.05, 2.55, 0.4), 8.05), &*map).ok());
  }
  // Beside it, a cube of 3 x 3 x 3 whole blocks seen free: its middle block has
  // no unknown anywhere near, its outer blocks face unallocated ones.
  const int b = map->block_size();
  VoxelState before, after;
  for (int z = 2 * b; z < 5 * b; ++z)
    for (int y = 2 * b; y < 5 * b; ++y)
      for (int x = 6 * b; x < 9 * b; ++x)
        for (int miss = 0; miss < 2; ++miss) map->Update(Eigen::Vector3i(x, y, z), false, &before, &after);
  ASSERT_EQ(map->State(Eigen::Vector3i(7 * b, 3 * b, 3 * b)), VoxelState::kFree);
  // Blocks with an even x index only, to check the filter too.
  for (const bool all : {true, false}) {
    const auto take = [&](const Eigen::Vector3i& block) { return all || block.x() % 2 == 0; };
    std::vector<std::pair<Eigen::Vector3i, Eigen::Vector3i>> expected, got;
    map->ForEachVoxelInState(VoxelState::kFree, [&](const Eigen::Vector3i& v) {
      if (!take(v / map->block_size())) return;
      Eigen::Vector3i steps = Eigen::Vector3i::Zero();
      for (int a = 0; a < 3; ++a)
        for (int s : {-1, 1}) {
          const Eigen::Vector3i u = v + Eigen::Vector3i::Unit(a) * s;
          if (map->InMap(u) && map->State(u) == VoxelState::kUnknown) steps[a] += s;
        }
      if (steps != Eigen::Vector3i::Zero()) expected.emplace_back(v, steps);
    });
    map->ForEachFrontierVoxel([&](const Eigen::Vector3i& v, const Eigen::Vector3i& steps) { got.emplace_back(v, steps); },
                              take);
    EXPECT_GT(expected.size(), 100u);
    ASSERT_EQ(got.size(), expected.size()) << "all blocks: " << all;
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].first, expected[i].first) << i;
      ASSERT_EQ(got[i].second, expected[i].second) << i;
    }
  }
}

}  // namespace
}  // namespace predrecon
