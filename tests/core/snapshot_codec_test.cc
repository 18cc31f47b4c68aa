#include "core/snapshot_codec.h"

#include <chrono>
#include <cstdio>
#include <functional>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using testing::SmallMapContent;

void ExpectSameContent(const SnapshotContent& a, const SnapshotContent& b) {
  EXPECT_EQ(a.geometry.origin_m, b.geometry.origin_m);
  EXPECT_EQ(a.geometry.resolution_m, b.geometry.resolution_m);
  EXPECT_EQ(a.geometry.dims_vox, b.geometry.dims_vox);
  EXPECT_EQ(a.geometry.block_size_vox, b.geometry.block_size_vox);
  EXPECT_EQ(a.map_version, b.map_version);
  EXPECT_EQ(a.distinct_view_distance_m, b.distinct_view_distance_m);
  EXPECT_EQ(a.distinct_view_angle_rad, b.distinct_view_angle_rad);
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  for (std::size_t i = 0; i < a.blocks.size(); ++i) {
    EXPECT_EQ(a.blocks[i].index, b.blocks[i].index) << i;
    EXPECT_EQ(a.blocks[i].states, b.blocks[i].states) << i;
    EXPECT_EQ(a.blocks[i].observations, b.blocks[i].observations) << i;
  }
}

// Builds the blocks of a grid from a per-voxel state function (all-unknown
// blocks are left out, as a map leaves them unallocated).
SnapshotContent BuildContent(const SnapshotGeometry& g, const std::function<uint8_t(int, int, int)>& state,
                             std::mt19937* rng) {
  SnapshotContent c;
  c.geometry = g;
  const Eigen::Vector3i nb = g.BlockDims();
  const int b = g.block_size_vox;
  std::uniform_int_distribution<int> count(1, 8);
  for (int bz = 0; bz < nb.z(); ++bz) {
    for (int by = 0; by < nb.y(); ++by) {
      for (int bx = 0; bx < nb.x(); ++bx) {
        SnapshotBlock block;
        block.index = {bx, by, bz};
        block.states.assign(g.VoxelsPerBlock(), 0);
        bool any = false;
        for (int v = 0; v < g.VoxelsPerBlock(); ++v) {
          const int x = bx * b + v % b, y = by * b + (v / b) % b, z = bz * b + v / (b * b);
          if (x >= g.dims_vox.x() || y >= g.dims_vox.y() || z >= g.dims_vox.z()) continue;
          const uint8_t s = state(x, y, z);
          block.states[v] = s;
          any |= s != 0;
          if (s == 2) block.observations.push_back(static_cast<uint16_t>(count(*rng)));
        }
        if (any) c.blocks.push_back(std::move(block));
      }
    }
  }
  return c;
}

TEST(SnapshotCodecTest, RoundTripIsExact) {
  const SnapshotContent content = SmallMapContent();
  auto snapshot = EncodeSnapshot(content);
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  EXPECT_EQ(snapshot->block_count(), 4u);
  EXPECT_EQ(snapshot->occupied_count(), 4u * 64);
  auto decoded = DecodeSnapshot(*snapshot);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ExpectSameContent(content, *decoded);
}

TEST(SnapshotCodecTest, RoundTripWithPartialEdgeBlocksAndRandomStates) {
  SnapshotGeometry g;
  g.origin_m = {1.25, -3.0, 0.5};
  g.resolution_m = 0.2;
  g.dims_vox = {37, 21, 10};  // not multiples of the block size
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> state(0, 2);
  const SnapshotContent content = BuildContent(g, [&](int, int, int) { return uint8_t(state(rng)); }, &rng);
  auto snapshot = EncodeSnapshot(content);
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  auto decoded = DecodeSnapshot(*snapshot);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ExpectSameContent(content, *decoded);
  EXPECT_EQ(ToDenseStates(content), ToDenseStates(*decoded));
}

TEST(SnapshotCodecTest, EncoderRejectsInconsistentContent) {
  SnapshotContent c = SmallMapContent();
  std::swap(c.blocks[0], c.blocks[1]);
  EXPECT_THAT(EncodeSnapshot(c).status().message(), HasSubstr("ascending"));
  c = SmallMapContent();
  c.blocks[0].observations.pop_back();
  EXPECT_THAT(EncodeSnapshot(c).status().message(), HasSubstr("observations"));
  c = SmallMapContent();
  c.blocks[0].states[5] = 3;
  EXPECT_THAT(EncodeSnapshot(c).status().message(), HasSubstr("unknown state"));
  c = SmallMapContent();
  c.geometry.dims_vox = {12, 16, 8};  // block (1, y, 0) now sticks out of the grid in x
  EXPECT_THAT(EncodeSnapshot(c).status().message(), HasSubstr("outside the grid"));
}

TEST(SnapshotCodecTest, EveryCorruptedByteIsRejected) {
  const v1::VoxelMapSnapshot good = EncodeSnapshot(SmallMapContent()).value();
  for (std::size_t i = 0; i < good.payload().size(); ++i) {
    v1::VoxelMapSnapshot bad = good;
    (*bad.mutable_payload())[i] ^= 0x01;
    auto decoded = DecodeSnapshot(bad);
    ASSERT_FALSE(decoded.ok()) << "flipped byte " << i;
    EXPECT_EQ(decoded.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(decoded.status().message(), HasSubstr("map.payload: corrupted"));
  }
}

TEST(SnapshotCodecTest, TruncatedAndInconsistentHeadersAreRejected) {
  const v1::VoxelMapSnapshot good = EncodeSnapshot(SmallMapContent()).value();
  v1::VoxelMapSnapshot bad = good;
  bad.mutable_payload()->resize(good.payload().size() / 2);
  EXPECT_FALSE(DecodeSnapshot(bad).ok());

  // A consistent CRC over a payload that lies about its content: caught by the
  // structural checks, not by the CRC.
  bad = good;
  bad.set_occupied_count(good.occupied_count() - 1);
  auto decoded = DecodeSnapshot(bad);
  ASSERT_FALSE(decoded.ok());
  EXPECT_THAT(decoded.status().message(), HasSubstr("occupied"));

  bad = good;
  bad.set_block_count(3);
  EXPECT_FALSE(DecodeSnapshot(bad).ok());

  bad = good;
  bad.set_raw_payload_bytes(good.raw_payload_bytes() + 1);
  EXPECT_FALSE(DecodeSnapshot(bad).ok());

  bad = good;
  bad.set_raw_payload_bytes(1u << 31);  // a would-be decompression bomb
  EXPECT_THAT(DecodeSnapshot(bad).status().message(), HasSubstr("raw_payload_bytes"));

  bad = good;
  bad.set_dim_y_vox(8);  // blocks at y = 1 now lie outside the grid
  EXPECT_FALSE(DecodeSnapshot(bad).ok());
}

TEST(SnapshotCodecTest, ADeltaKeepsItsBaseAndAppliesToIt) {
  const SnapshotContent base = SmallMapContent();  // blocks (0,0,0), (1,0,0), (0,1,0), (1,1,0)
  SnapshotContent delta;
  delta.geometry = base.geometry;
  delta.map_version = base.map_version + 3;
  delta.distinct_view_distance_m = base.distinct_view_distance_m;
  delta.distinct_view_angle_rad = base.distinct_view_angle_rad;
  delta.base = SnapshotKey{base.map_version, 0xabcdef01u};
  // One block changed (its surface gone) and two new ones above the others.
  SnapshotBlock changed = base.blocks[1];
  std::fill(changed.states.begin(), changed.states.end(), static_cast<uint8_t>(VoxelStateCode::kFree));
  changed.observations.clear();
  SnapshotBlock inserted;
  inserted.states.assign(512, static_cast<uint8_t>(VoxelStateCode::kOccupied));
  inserted.observations.assign(512, 3);
  SnapshotContent other = base;  // a grid with a second layer of blocks, for the new ones
  other.geometry.dims_vox = {16, 16, 16};
  delta.geometry = other.geometry;
  SnapshotBlock above = inserted;
  above.index = {0, 0, 1};
  SnapshotBlock above_last = inserted;
  above_last.index = {1, 1, 1};
  delta.blocks = {changed, above, above_last};

  auto encoded = EncodeSnapshot(delta);
  ASSERT_TRUE(encoded.ok()) << encoded.status();
  ASSERT_TRUE(encoded->has_base());
  EXPECT_EQ(encoded->base().map_version(), base.map_version);
  EXPECT_EQ(encoded->base().payload_crc32(), 0xabcdef01u);
  EXPECT_EQ(encoded->block_count(), 3u);
  auto decoded = DecodeSnapshot(*encoded);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  ASSERT_TRUE(decoded->base.has_value());
  EXPECT_EQ(*decoded->base, *delta.base);
  ExpectSameContent(*decoded, delta);

  SnapshotContent whole = other;
  ASSERT_TRUE(ApplySnapshotDelta(*decoded, &whole).ok());
  EXPECT_FALSE(whole.base.has_value());
  EXPECT_EQ(whole.map_version, delta.map_version);
  ASSERT_EQ(whole.blocks.size(), 6u);
  const std::vector<Eigen::Vector3i> order = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  for (std::size_t i = 0; i < order.size(); ++i) EXPECT_EQ(whole.blocks[i].index, order[i]) << i;
  EXPECT_EQ(whole.blocks[1].states, changed.states);
  EXPECT_TRUE(whole.blocks[1].observations.empty());
  EXPECT_EQ(whole.blocks[0].states, base.blocks[0].states);
  EXPECT_EQ(whole.blocks[5].observations, inserted.observations);
  EXPECT_TRUE(EncodeSnapshot(whole).ok());

  // Refused, the map unchanged: another version, another grid, a delta as
  // the map, a whole map as the delta.
  SnapshotContent at_other_version = other;
  at_other_version.map_version += 1;
  EXPECT_EQ(ApplySnapshotDelta(delta, &at_other_version).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(at_other_version.blocks.size(), 4u);
  SnapshotContent small = base;
  EXPECT_THAT(ApplySnapshotDelta(delta, &small).message(), HasSubstr("grid"));
  SnapshotContent as_map = delta;
  EXPECT_EQ(ApplySnapshotDelta(delta, &as_map).code(), absl::StatusCode::kInvalidArgument);
  SnapshotContent target = other;
  EXPECT_EQ(ApplySnapshotDelta(other, &target).code(), absl::StatusCode::kInvalidArgument);
}

TEST(SnapshotCodecTest, AChainResolvesDeltasOnAnsweredSnapshotsOnly) {
  SnapshotContent first = SmallMapContent();
  auto first_wire = EncodeSnapshot(first);
  ASSERT_TRUE(first_wire.ok());
  SnapshotContent delta = first;
  delta.map_version = first.map_version + 1;
  delta.blocks = {first.blocks[2]};
  delta.blocks[0].states[100] = static_cast<uint8_t>(VoxelStateCode::kUnknown);
  delta.base = KeyOf(*first_wire);
  auto delta_wire = EncodeSnapshot(delta);
  ASSERT_TRUE(delta_wire.ok());

  SnapshotChain chain;
  ASSERT_TRUE(chain.Resolve(*first_wire).ok());
  auto whole = chain.Resolve(*delta_wire);
  ASSERT_TRUE(whole.ok()) << whole.status();
  SnapshotContent expected = first;
  expected.map_version = delta.map_version;
  expected.blocks[2] = delta.blocks[0];
  ExpectSameContent(*whole, expected);

  // A delta on a snapshot the chain never saw answered: FAILED_PRECONDITION naming the field.
  SnapshotChain unanswered;
  ASSERT_TRUE(unanswered.Resolve(*first_wire, /*answered=*/false).ok());
  auto missing = unanswered.Resolve(*delta_wire, true, "plan_request.map");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(missing.status().message(), HasSubstr("plan_request.map.base"));
  // Only the last `keep` answered maps are kept.
  SnapshotChain short_memory(1);
  ASSERT_TRUE(short_memory.Resolve(*first_wire).ok());
  ASSERT_TRUE(short_memory.Resolve(*delta_wire).ok());
  EXPECT_EQ(short_memory.Resolve(*delta_wire).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(SnapshotCodecTest, EmptyMapEncodes) {
  SnapshotContent c;
  c.geometry.dims_vox = {10, 10, 10};
  auto snapshot = EncodeSnapshot(c);
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  auto decoded = DecodeSnapshot(*snapshot);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_TRUE(decoded->blocks.empty());
}

// The API's size aim: a half-explored 45 x 45 x 23 m map at 0.1 m in <= 1 MB.
// The map: a 15 x 25 x 14 m building with a ground plane; everything within
// 20 m of the building's centre on the -x side observed (free space, the
// building's shell and the ground occupied, each with 1-8 observations), the
// rest unknown.
TEST(SnapshotCodecTest, HalfExploredPalaceSizeMapIsUnderOneMegabyte) {
  SnapshotGeometry g;
  g.origin_m = {-22.5, -22.5, 0.0};
  g.resolution_m = 0.1;
  g.dims_vox = {450, 450, 230};
  const Eigen::Vector3i lo(150, 100, 0), hi(300, 350, 140);  // the building, voxels
  const Eigen::Vector3d centre(225, 225, 70);
  auto state = [&](int x, int y, int z) -> uint8_t {
    const double r2 = (Eigen::Vector3d(x, y, z) - centre).squaredNorm();
    if (x >= 225 || r2 > 200.0 * 200.0) return 0;  // unexplored half
    if (z == 0) return 2;                          // ground
    const bool inside = x >= lo.x() && x < hi.x() && y >= lo.y() && y < hi.y() && z < hi.z();
    if (!inside) return 1;
    const bool shell = x == lo.x() || y == lo.y() || y == hi.y() - 1 || z == hi.z() - 1;
    return shell ? 2 : 0;  // the interior stays unknown
  };
  std::mt19937 rng(11);
  const SnapshotContent content = BuildContent(g, state, &rng);
  const auto t0 = std::chrono::steady_clock::now();
  auto snapshot = EncodeSnapshot(content);
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_TRUE(snapshot.ok()) << snapshot.status();
  auto decoded = DecodeSnapshot(*snapshot);
  const auto t2 = std::chrono::steady_clock::now();
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  const std::size_t wire_bytes = snapshot->ByteSizeLong();
  std::printf("half-explored 450x450x230 map: %zu blocks, %u occupied voxels, %zu bytes on the wire "
              "(raw payload %u bytes); encode %.1f ms, decode %.1f ms\n",
              content.blocks.size(), snapshot->occupied_count(), wire_bytes, snapshot->raw_payload_bytes(),
              std::chrono::duration<double, std::milli>(t1 - t0).count(),
              std::chrono::duration<double, std::milli>(t2 - t1).count());
  EXPECT_LE(wire_bytes, 1u << 20);
  ExpectSameContent(content, *decoded);
}

}  // namespace
}  // namespace predrecon
