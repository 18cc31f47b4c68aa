// Euclidean distance field over a VoxelMap, updated incrementally
// after FIESTA (Han et al., 2019): every voxel keeps its closest obstacle
// voxel and the distance to it; new obstacles start a lowering wave (BFS over
// 26-neighbours), removed ones clear the voxels that pointed at them (found
// through per-obstacle linked lists) and re-seed them from their neighbours.
// Distances are kept up to max_distance_m; beyond that (and where no obstacle
// has ever been near) a query answers max_distance_m. Unknown space is not an
// obstacle here; the planner treats it separately.
//
// Storage: the ESDF allocates its own blocks (the map's block size) where the
// wave reaches, in flat arrays; a voxel is addressed by (block << 3 * shift) |
// voxel-in-block, so the wave and the linked lists never divide, and each
// block knows its 26 neighbours. Distances between voxel centres are square
// roots of integers: the ESDF keeps and compares the squared integers and
// takes the square root only in queries. A voxel queued again before it was
// popped is offered once per closest obstacle, not once per queueing (the
// result is the same). The cost of an update grows with the volume within
// max_distance_m of the changed obstacles.
//
// Memory: about 21 bytes per voxel of every block within max_distance_m of an
// obstacle. The arrays are reserved for the whole map at creation (up to 2^25
// voxels): address space, not memory, until the blocks are used.
//
// Units: metres. Thread-safety: queries may run concurrently with each other,
// not with Update/Rebuild.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "core/voxel_map.h"

namespace predrecon {

struct EsdfOptions {
  // Distances are tracked up to this far from an obstacle; farther voxels
  // (and queries) read max_distance_m. 1 m by default: the planner needs
  // 0.8 m of clearance, and the cost grows quickly with this value. On the
  // map benchmark (predrecon-bench-map, 2-core machine) 1 m takes about
  // 1.3 ms per depth frame and 150 ms for a rebuild; 2 m about 5 ms and 310 ms.
  double max_distance_m = 1.0;
  absl::Status Validate() const;
};

struct EsdfUpdateStats {
  int64_t inserted = 0;     // obstacles added
  int64_t removed = 0;      // obstacles removed
  int64_t voxels_changed = 0;
  double seconds = 0.0;
};

class Esdf {
 public:
  // Borrows `map`, which must outlive the ESDF. INVALID_ARGUMENT for bad
  // options or a map of 2^31 voxels or more.
  static absl::StatusOr<std::unique_ptr<Esdf>> Create(const VoxelMap* map, EsdfOptions options = {});
  ~Esdf();

  // Applies the changes of one or more integrations (depth_integrator.h).
  EsdfUpdateStats Update(const std::vector<Eigen::Vector3i>& newly_occupied,
                         const std::vector<Eigen::Vector3i>& newly_freed);
  // Recomputes everything from the map's occupied voxels.
  EsdfUpdateStats Rebuild();

  // Distance from the voxel's centre to the nearest occupied voxel's centre,
  // metres, at most max_distance_m.
  double VoxelDistance(const Eigen::Vector3i& v) const;
  // Trilinear interpolation of the voxel distances at `p_m`; with `gradient`
  // also its gradient (metres per metre).
  double Distance(const Eigen::Vector3d& p_m, Eigen::Vector3d* gradient = nullptr) const;
  // The closest obstacle voxel of `v`, if one lies within max_distance_m.
  bool ClosestObstacle(const Eigen::Vector3i& v, Eigen::Vector3i* obstacle) const;

  double max_distance_m() const { return options_.max_distance_m; }

 private:
  // Per voxel: its closest obstacle and its place in that obstacle's list of
  // the voxels whose closest it is (voxel references, kNone when none).
  struct Link {
    uint32_t closest;
    uint32_t prev;
    uint32_t next;
  };
  struct BlockBase {
    int32_t x, y, z;  // voxel coordinates of the block's first voxel
    int32_t slot;     // the map's block slot
  };

  Esdf(const VoxelMap* map, EsdfOptions options);
  // The reference of voxel `v` (in map), or kNone when its block is not
  // allocated; RefOrAllocate allocates the block.
  uint32_t Ref(const Eigen::Vector3i& v) const;
  uint32_t RefOrAllocate(const Eigen::Vector3i& v);
  // Allocates the block at `slot`, first voxel (x, y, z); returns its index.
  int32_t AllocateBlock(int64_t slot, int x, int y, int z);
  Eigen::Vector3i Coords(uint32_t ref) const;
  void SetClosest(uint32_t voxel, uint32_t obstacle, int32_t dist_sq);
  // The neighbour block `k` (0..26, x fastest, as in neighbours_) of `block`,
  // allocated.
  int32_t AllocateNeighbour(int32_t block, int k);
  int64_t Propagate();
  template <bool kFloatTies>
  int64_t PropagateImpl();

  const VoxelMap* map_;
  EsdfOptions options_;
  float max_vox_ = 10.0f;
  int32_t max_sq_ = 100;  // largest squared voxel distance within max_vox_
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i block_dims_ = Eigen::Vector3i::Zero();
  int shift_ = 3;        // log2 of the block size
  int block_ = 8;        // block size, voxels
  std::vector<int32_t> table_;  // map block slot -> index into bases_, -1 if none
  std::vector<BlockBase> bases_;
  // Per block: the indices of the 3 x 3 x 3 blocks around it (x fastest), -1
  // where not allocated or outside the map.
  std::vector<std::array<int32_t, 27>> neighbours_;
  // By voxel reference (block index << 3 * shift_ | voxel in block):
  std::vector<int32_t> dist_sq_;  // squared distance to the closest obstacle, voxels^2; kFar if none
  std::vector<Link> links_;
  std::vector<uint32_t> head_;    // for obstacle voxels: first voxel whose closest it is
  std::vector<uint8_t> settled_;  // 1: popped from the wave since last queued
  std::vector<uint32_t> queue_;   // the wave, FIFO from queue_head_
  std::size_t queue_head_ = 0;
};

}  // namespace predrecon
