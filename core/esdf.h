// Euclidean distance field over a VoxelMap, updated incrementally
// after FIESTA (Han et al., 2019): every voxel keeps its closest obstacle
// voxel and the distance to it; new obstacles start a lowering wave (BFS over
// 26-neighbours), removed ones clear the voxels that pointed at them (found
// through per-obstacle linked lists) and re-seed them from their neighbours.
// Distances are kept up to max_distance_m; beyond that (and where no obstacle
// has ever been near) a query answers max_distance_m. Unknown space is not an
// obstacle here; the planner treats it separately.
//
// Units: metres. Thread-safety: queries may run concurrently with each other,
// not with Update/Rebuild.
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "core/voxel_map.h"

namespace predrecon {

struct EsdfOptions {
  double max_distance_m = 2.0;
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
  struct Block;
  Esdf(const VoxelMap* map, EsdfOptions options);
  Block* GetBlock(int64_t voxel, bool allocate);
  const Block* FindBlock(int64_t voxel) const;
  void SetClosest(int64_t voxel, int64_t obstacle, float dist_vox);
  void Unlink(int64_t voxel, Block* block, int i);
  float DistVox(int64_t a, int64_t b) const;
  int64_t Propagate();

  const VoxelMap* map_;
  EsdfOptions options_;
  float max_vox_ = 20.0f;
  std::vector<int32_t> table_;  // map block slot -> index into blocks_
  std::vector<std::unique_ptr<Block>> blocks_;
  std::deque<int64_t> queue_;
};

}  // namespace predrecon
