// Encoding and decoding of VoxelMapSnapshot, the map as it travels to the
// planner (format: docs/api.md, "Map snapshots").
//
// The content is a set of blocks of block_size_vox^3 voxels; voxels in no
// block are unknown. Each block lists its voxel states (x fastest, then y,
// then z) and one observation count (distinct viewpoints that saw it) per
// occupied voxel, in the same order. The wire form run-length encodes the
// states, varint-codes the counts and deflates the lot: free space and
// unknown space cost almost nothing, so a half-explored 45 x 45 x 23 m map at
// 0.1 m stays well under 1 MB.
//
// Thread-safety: free functions on values; safe to call concurrently.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include <Eigen/Core>
#include "predrecon/v1/map.pb.h"

namespace predrecon {

// Values of a voxel state; the same numbers as v1::VoxelState.
enum class VoxelStateCode : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

struct SnapshotGeometry {
  Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();  // grid minimum corner, world frame
  double resolution_m = 0.1;                           // voxel edge, metres
  Eigen::Vector3i dims_vox = Eigen::Vector3i::Zero();  // grid size in voxels
  int block_size_vox = 8;                              // block edge in voxels, power of two

  // Blocks along each axis: ceil(dims / block size).
  Eigen::Vector3i BlockDims() const;
  int64_t BlockLinearIndex(const Eigen::Vector3i& block) const;
  int VoxelsPerBlock() const { return block_size_vox * block_size_vox * block_size_vox; }
  bool operator==(const SnapshotGeometry& o) const {
    return origin_m == o.origin_m && resolution_m == o.resolution_m && dims_vox == o.dims_vox &&
           block_size_vox == o.block_size_vox;
  }
};

struct SnapshotBlock {
  Eigen::Vector3i index = Eigen::Vector3i::Zero();  // block coordinates (voxel / block size)
  std::vector<uint8_t> states;          // VoxelsPerBlock() values of VoxelStateCode
  std::vector<uint16_t> observations;   // one per occupied voxel, in voxel order
};

// Which snapshot of a drone's map: its map_version and payload CRC (a
// delta's own, for a delta).
struct SnapshotKey {
  uint64_t map_version = 0;
  uint32_t payload_crc32 = 0;
  bool operator==(const SnapshotKey& o) const {
    return map_version == o.map_version && payload_crc32 == o.payload_crc32;
  }
  bool operator!=(const SnapshotKey& o) const { return !(*this == o); }
};
SnapshotKey KeyOf(const v1::VoxelMapSnapshot& snapshot);

struct SnapshotContent {
  SnapshotGeometry geometry;
  uint64_t map_version = 0;
  double distinct_view_distance_m = 0.0;
  double distinct_view_angle_rad = 0.0;
  // Blocks in ascending BlockLinearIndex, each at most once.
  std::vector<SnapshotBlock> blocks;
  // Set: a delta against the snapshot `base` names (VoxelMapSnapshot.base);
  // `blocks` are the blocks that changed since, every other one is as there.
  std::optional<SnapshotKey> base;
};

// `map` (a whole map, at the version `delta` is based on) with the delta's
// blocks put in: the whole map the delta stands for. INVALID_ARGUMENT, `map`
// unchanged, when `delta` is no delta, `map` is one, or their grids or
// versions differ. (The base's CRC is the caller's to check: content has
// none.)
absl::Status ApplySnapshotDelta(const SnapshotContent& delta, SnapshotContent* map);

// Resolves one drone's snapshots, full or delta, into whole maps, in the
// order they were sent (recordings, replays, a resumed mission). Keeps the
// last `keep` resolved maps, the bases later deltas may name.
class SnapshotChain {
 public:
  explicit SnapshotChain(int keep = 4) : keep_(keep < 1 ? 1 : keep) {}
  // The whole map `snapshot` stands for; kept as a base for later deltas
  // when `answered` (a client bases deltas only on snapshots the planner
  // answered). Errors: DecodeSnapshot's; FAILED_PRECONDITION naming
  // `field`.base when it is a delta whose base is none of the kept maps.
  absl::StatusOr<SnapshotContent> Resolve(const v1::VoxelMapSnapshot& snapshot, bool answered = true,
                                          const std::string& field = "map");

 private:
  int keep_;
  std::deque<std::pair<SnapshotKey, SnapshotContent>> kept_;  // most recent last
};

struct SnapshotCodecOptions {
  // zlib level, 1 (fastest) to 9 (smallest). 1 by default: the payload is
  // already run-length coded, so higher levels buy little. Measured on the
  // half-explored 45 x 45 x 23 m map of snapshot_codec_test (2-core machine):
  // level 1 gives 118,744 bytes on the wire and encodes in about 6.7 ms,
  // level 3 gives 109,696 bytes in about 9 ms; decoding takes the same time
  // (about 4 ms) at both. Either is far under the 1 MB aim.
  int compression_level = 1;
  absl::Status Validate() const;
};

// Encodes `content`. INVALID_ARGUMENT when the content is inconsistent (bad
// geometry, blocks out of order or out of range, wrong state counts, occupied
// voxels outside the grid).
absl::StatusOr<v1::VoxelMapSnapshot> EncodeSnapshot(const SnapshotContent& content,
                                                    const SnapshotCodecOptions& options = {});

// Checks what can be checked without inflating: version, encoding, geometry,
// sizes. INVALID_ARGUMENT names the field, prefixed by `field`.
absl::Status ValidateSnapshotHeader(const v1::VoxelMapSnapshot& snapshot,
                                    const std::string& field = "map");

// Decodes and fully checks a snapshot (header, CRC, every run and count).
// INVALID_ARGUMENT naming the field on any inconsistency: a corrupted or
// truncated snapshot never decodes to a wrong map.
absl::StatusOr<SnapshotContent> DecodeSnapshot(const v1::VoxelMapSnapshot& snapshot,
                                               const std::string& field = "map");

// A dense grid view for tests and small maps: index x + dx * (y + dy * z).
std::vector<uint8_t> ToDenseStates(const SnapshotContent& content);

}  // namespace predrecon
