// The per-drone cache (drone_cache.h): the incrementally updated ESDF
// against one rebuilt from scratch, snapshot reuse, S_I reuse, LRU eviction.
#include "planner_service/drone_cache.h"

#include <gtest/gtest.h>

#include "core/depth_integrator.h"
#include "core/snapshot_codec.h"
#include "sim/building_generator.h"
#include "sim/renderer.h"

namespace predrecon::planner {
namespace {

class DroneCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto scene = sim::BuiltInScene("box_house");
    ASSERT_TRUE(scene.ok());
    auto renderer = sim::Renderer::Create(*scene);
    ASSERT_TRUE(renderer.ok());
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(-10, -10, 0), Eigen::Vector3d(10, 10, 8));
    auto map = VoxelMap::Create(o);
    ASSERT_TRUE(map.ok());
    DepthIntegrator integrator;
    const PinholeCamera camera = PinholeCamera::FromFov(160, 120, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
    uint64_t mark = 0;
    // Around the house: a snapshot after each stretch of frames.
    for (int i = 0; i < 12; ++i) {
      const double a = -M_PI / 2 + i * M_PI / 8;
      Pose4 pose;
      pose.position_m = {7.0 * std::cos(a), 7.0 * std::sin(a), 2.5};
      pose.yaw_rad = a + M_PI;
      auto frame = renderer->RenderDepth(camera, CameraPoseInWorld(pose));
      ASSERT_TRUE(frame.ok());
      ASSERT_TRUE(integrator.Integrate(*frame, &*map).ok());
      if (i % 4 == 3) {
        snapshots_.push_back(map->ToSnapshotContent());
        uint64_t next = 0;
        deltas_.push_back(map->ChangedBlocksContent(mark, &next));
        mark = next;
      }
    }
  }

  // Every voxel's distance in `a` equals the one in a fresh ESDF of the same map.
  static void ExpectSameAsRebuilt(const DroneMapState& state, const EsdfOptions& options) {
    auto fresh = Esdf::Create(&state.map(), options);
    ASSERT_TRUE(fresh.ok());
    (*fresh)->Rebuild();
    const Eigen::Vector3i dims = state.map().dims_vox();
    int64_t differ = 0, checked = 0;
    for (int z = 0; z < dims.z(); z += 1)
      for (int y = 0; y < dims.y(); y += 2)
        for (int x = 0; x < dims.x(); x += 2) {
          const Eigen::Vector3i v(x, y, z);
          ++checked;
          differ += std::abs(state.esdf().VoxelDistance(v) - (*fresh)->VoxelDistance(v)) > 1e-9;
        }
    EXPECT_EQ(differ, 0) << " of " << checked;
  }

  std::vector<SnapshotContent> snapshots_;
  // The blocks changed since the snapshot before (the first: every block).
  std::vector<SnapshotContent> deltas_;
};

TEST_F(DroneCacheTest, TheIncrementalEsdfEqualsARebuild) {
  ASSERT_EQ(snapshots_.size(), 3u);
  EsdfOptions options;
  DroneMapState state;
  MapSyncStats stats;
  ASSERT_TRUE(state.Sync(snapshots_[0], 11, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kBuilt);
  for (int k = 1; k < 3; ++k) {
    ASSERT_TRUE(state.Sync(snapshots_[k], 11 + k, options, &stats).ok());
    EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
    EXPECT_GT(stats.newly_occupied, 0);
    EXPECT_EQ(state.map().occupied_count(), static_cast<int64_t>(state.map().OccupiedVoxels().size()));
    EXPECT_EQ(state.occupied_voxels(), state.map().OccupiedVoxels());
    ExpectSameAsRebuilt(state, options);
  }
  // Going back to an older snapshot frees voxels: still the same as a rebuild.
  ASSERT_TRUE(state.Sync(snapshots_[0], 11, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
  EXPECT_GT(stats.newly_freed, 0);
  EXPECT_EQ(stats.newly_occupied, 0);
  EXPECT_EQ(state.occupied_voxels(), state.map().OccupiedVoxels());
  ExpectSameAsRebuilt(state, options);
}

TEST_F(DroneCacheTest, ADeferredEsdfUpdateIsFinishedOnRequestOrByTheNextSync) {
  ASSERT_EQ(snapshots_.size(), 3u);
  EsdfOptions options;
  DroneMapState state;
  MapSyncStats stats;
  // Built: the map at once, the ESDF (all at its cap) until FinishEsdf.
  ASSERT_TRUE(state.Sync(snapshots_[0], 11, options, &stats, /*defer_esdf=*/true).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kBuilt);
  EXPECT_TRUE(state.esdf_pending());
  EXPECT_EQ(state.occupied_voxels(), state.map().OccupiedVoxels());
  ASSERT_FALSE(state.occupied_voxels().empty());
  EXPECT_EQ(state.esdf().VoxelDistance(state.occupied_voxels().front()), options.max_distance_m);
  state.FinishEsdf();
  EXPECT_FALSE(state.esdf_pending());
  EXPECT_EQ(state.esdf().VoxelDistance(state.occupied_voxels().front()), 0.0);
  ExpectSameAsRebuilt(state, options);
  state.FinishEsdf();  // nothing left: no change
  ExpectSameAsRebuilt(state, options);
  // Updated and deferred, then the next sync comes first: it finishes the
  // deferred update before its own.
  ASSERT_TRUE(state.Sync(snapshots_[1], 12, options, &stats, /*defer_esdf=*/true).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
  EXPECT_TRUE(state.esdf_pending());
  ASSERT_TRUE(state.Sync(snapshots_[2], 13, options, &stats).ok());
  EXPECT_FALSE(state.esdf_pending());
  ExpectSameAsRebuilt(state, options);
  // The same snapshot again (reused) after a deferred one: finished too.
  ASSERT_TRUE(state.Sync(snapshots_[1], 14, options, &stats, /*defer_esdf=*/true).ok());
  ASSERT_TRUE(state.Sync(snapshots_[1], 14, options, &stats, /*defer_esdf=*/true).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kReused);
  EXPECT_FALSE(state.esdf_pending());
  ExpectSameAsRebuilt(state, options);
}

TEST_F(DroneCacheTest, FreedVoxelsInsideABlockAreFound) {
  SnapshotContent before = snapshots_[2];
  SnapshotContent after = before;
  // Free the first occupied voxel of some block.
  int64_t freed = 0;
  for (SnapshotBlock& block : after.blocks) {
    if (block.observations.size() < 2) continue;
    for (std::size_t i = 0; i < block.states.size(); ++i)
      if (block.states[i] == static_cast<uint8_t>(VoxelStateCode::kOccupied)) {
        block.states[i] = static_cast<uint8_t>(VoxelStateCode::kFree);
        block.observations.erase(block.observations.begin());
        ++freed;
        break;
      }
    if (freed == 5) break;
  }
  ASSERT_EQ(freed, 5);
  std::vector<Eigen::Vector3i> occupied, removed;
  DiffOccupied(OccupiedVoxelsOf(before), OccupiedVoxelsOf(after), after.geometry, &occupied, &removed);
  EXPECT_TRUE(occupied.empty());
  ASSERT_EQ(removed.size(), 5u);
  auto map = VoxelMap::FromSnapshotContent(before);
  ASSERT_TRUE(map.ok());
  for (const Eigen::Vector3i& v : removed) EXPECT_TRUE(map->IsOccupied(v)) << v.transpose();
  EsdfOptions options;
  DroneMapState state;
  ASSERT_TRUE(state.Sync(before, 1, options).ok());
  MapSyncStats stats;
  ASSERT_TRUE(state.Sync(after, 2, options, &stats).ok());
  EXPECT_EQ(stats.newly_freed, 5);
  for (const Eigen::Vector3i& v : removed) EXPECT_FALSE(state.map().IsOccupied(v));
  ExpectSameAsRebuilt(state, options);
}

TEST_F(DroneCacheTest, ADeltaOnTheLastSnapshotGivesTheWholeSnapshotsMapAndEsdf) {
  EsdfOptions options;
  DroneMapState by_delta, whole;
  MapSyncStats stats;
  ASSERT_TRUE(by_delta.Sync(snapshots_[0], 100, options).ok());
  for (int k = 1; k < 3; ++k) {
    SnapshotContent delta = deltas_[k];
    ASSERT_LT(delta.blocks.size(), snapshots_[k].blocks.size());
    ASSERT_GT(delta.blocks.size(), 0u);
    delta.base = SnapshotKey{snapshots_[k - 1].map_version, static_cast<uint32_t>(100 + k - 1)};
    ASSERT_TRUE(by_delta.Sync(delta, 100 + k, options, &stats).ok());
    EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
    EXPECT_GT(stats.newly_occupied, 0);
    ASSERT_TRUE(whole.Sync(snapshots_[k], 200 + k, options).ok());
    EXPECT_EQ(by_delta.occupied_voxels(), whole.occupied_voxels());
    EXPECT_EQ(by_delta.occupied_voxels(), by_delta.map().OccupiedVoxels());
    EXPECT_EQ(by_delta.occupied_counts(), whole.occupied_counts());
    ASSERT_EQ(by_delta.occupied_counts().size(), by_delta.occupied_voxels().size());
    int64_t seen_twice = 0;
    for (std::size_t i = 0; i < by_delta.occupied_voxels().size(); ++i) {
      ASSERT_EQ(by_delta.occupied_counts()[i], by_delta.map().ObservationCount(by_delta.occupied_voxels()[i])) << i;
      seen_twice += by_delta.occupied_counts()[i] >= 2;
    }
    EXPECT_GT(seen_twice, 0);
    EXPECT_EQ(by_delta.map().version(), snapshots_[k].map_version);
    EXPECT_EQ(EncodeSnapshot(by_delta.map().ToSnapshotContent())->payload(),
              EncodeSnapshot(whole.map().ToSnapshotContent())->payload());
    ExpectSameAsRebuilt(by_delta, options);
  }
  // The same delta again is the same snapshot: reused.
  SnapshotContent again = deltas_[2];
  again.base = SnapshotKey{snapshots_[1].map_version, 101};
  ASSERT_TRUE(by_delta.Sync(again, 102, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kReused);
  // A delta on a map the state does not hold (another CRC, another version,
  // or no map at all) is refused, naming the field, and changes nothing.
  SnapshotContent wrong = deltas_[2];
  wrong.map_version += 1;
  wrong.base = SnapshotKey{snapshots_[2].map_version, 999};
  absl::Status refused = by_delta.Sync(wrong, 103, options);
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.message().find("map.base"), std::string::npos) << refused;
  EXPECT_EQ(by_delta.map().version(), snapshots_[2].map_version);
  wrong.base = SnapshotKey{snapshots_[0].map_version, 100};
  EXPECT_EQ(by_delta.Sync(wrong, 103, options).code(), absl::StatusCode::kFailedPrecondition);
  DroneMapState empty;
  EXPECT_EQ(empty.Sync(again, 102, options).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_FALSE(empty.has_map());
  // A whole snapshot after deltas is as good as ever.
  ASSERT_TRUE(by_delta.Sync(snapshots_[0], 300, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
  EXPECT_EQ(by_delta.occupied_voxels(), by_delta.map().OccupiedVoxels());
  ExpectSameAsRebuilt(by_delta, options);
}

TEST_F(DroneCacheTest, ADeltaThatEmptiesABlockOfItsSurfaceFreesItsVoxels) {
  const SnapshotContent& before = snapshots_[2];
  SnapshotContent delta = before;
  delta.blocks.clear();
  delta.map_version = before.map_version + 1;
  delta.base = SnapshotKey{before.map_version, 5};
  std::size_t freed = 0;
  for (const SnapshotBlock& block : before.blocks) {
    if (block.observations.size() < 3) continue;
    SnapshotBlock emptied = block;
    for (uint8_t& state : emptied.states)
      if (state == static_cast<uint8_t>(VoxelStateCode::kOccupied)) state = static_cast<uint8_t>(VoxelStateCode::kFree);
    emptied.observations.clear();
    freed += block.observations.size();
    delta.blocks.push_back(std::move(emptied));
    if (delta.blocks.size() == 2) break;
  }
  ASSERT_EQ(delta.blocks.size(), 2u);
  EsdfOptions options;
  DroneMapState state;
  ASSERT_TRUE(state.Sync(before, 5, options).ok());
  MapSyncStats stats;
  ASSERT_TRUE(state.Sync(delta, 6, options, &stats).ok());
  EXPECT_EQ(stats.newly_freed, static_cast<int64_t>(freed));
  EXPECT_EQ(stats.newly_occupied, 0);
  std::size_t occupied_before = 0;
  for (const SnapshotBlock& block : before.blocks) occupied_before += block.observations.size();
  EXPECT_EQ(state.map().occupied_count(), static_cast<int64_t>(occupied_before - freed));
  EXPECT_EQ(state.occupied_voxels(), state.map().OccupiedVoxels());
  ExpectSameAsRebuilt(state, options);
}

TEST_F(DroneCacheTest, TheSameSnapshotIsReusedAndOtherOptionsRebuild) {
  EsdfOptions options;
  DroneMapState state;
  MapSyncStats stats;
  ASSERT_TRUE(state.Sync(snapshots_[1], 7, options, &stats).ok());
  ASSERT_TRUE(state.Sync(snapshots_[1], 7, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kReused);
  // An unknown CRC never counts as the same snapshot.
  ASSERT_TRUE(state.Sync(snapshots_[1], 0, options, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kUpdated);
  EXPECT_EQ(stats.newly_occupied + stats.newly_freed, 0);
  EsdfOptions wider;
  wider.max_distance_m = 1.5;
  ASSERT_TRUE(state.Sync(snapshots_[1], 7, wider, &stats).ok());
  EXPECT_EQ(stats.kind, MapSyncStats::Kind::kBuilt);
  EXPECT_EQ(state.esdf().max_distance_m(), 1.5);
}

TEST(DroneMapStateTest, KeepsTheInternalSpaceOfTheSameSurface) {
  DroneMapState state;
  std::vector<Eigen::Vector3f> surface;
  for (int i = 0; i < 100; ++i) surface.emplace_back(i * 0.1f, 0.0f, 1.0f);
  InternalSpaceOptions options;
  EXPECT_EQ(state.FindInternalSpace(surface, options), nullptr);
  state.SetInternalSpace(surface, options, InternalSpace());
  EXPECT_NE(state.FindInternalSpace(surface, options), nullptr);
  InternalSpaceOptions other = options;
  other.clearance_m = 1.0;
  EXPECT_EQ(state.FindInternalSpace(surface, other), nullptr);
  surface[50].z() += 0.01f;
  EXPECT_EQ(state.FindInternalSpace(surface, options), nullptr);
}

TEST_F(DroneCacheTest, KeepsTheMostRecentlyUsedDrones) {
  DroneCache cache(2);
  EXPECT_EQ(cache.Take("a"), nullptr);
  auto make = [&] {
    auto state = std::make_unique<DroneMapState>();
    EXPECT_TRUE(state->Sync(snapshots_[0], 1, EsdfOptions()).ok());
    return state;
  };
  cache.Put("a", make());
  cache.Put("b", make());
  auto a = cache.Take("a");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(cache.Take("a"), nullptr);  // taken: a concurrent request builds its own
  cache.Put("a", std::move(a));         // "a" is now the most recent
  cache.Put("c", make());               // evicts "b"
  EXPECT_EQ(cache.size(), 2);
  EXPECT_EQ(cache.Take("b"), nullptr);
  EXPECT_NE(cache.Take("a"), nullptr);
  EXPECT_NE(cache.Take("c"), nullptr);
  // An empty state is not kept.
  cache.Put("d", std::make_unique<DroneMapState>());
  EXPECT_EQ(cache.size(), 0);
}

}  // namespace
}  // namespace predrecon::planner
