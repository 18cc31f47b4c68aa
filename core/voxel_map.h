// The volumetric map the drone builds (Section IV-C of the paper, after
// FIESTA): log-odds occupancy on voxel blocks allocated on demand, bounded to
// the target area plus a margin, with a record per surface voxel of the
// distinct viewpoints that observed it, and surface normals.
//
// Layout (after voxblox/nvblox): the map is a grid of `block_size_vox`^3
// voxel blocks. Because the map is bounded, blocks are found through a flat
// table over every possible block position (a perfect hash: one array load,
// no hashing, 4 bytes per possible block), and only blocks a ray has touched
// hold voxel data. Integrators (depth_integrator.h) and the ESDF (esdf.h) are
// separate classes that borrow the map.
//
// Frames and units: world frame, metres. Voxel (i, j, k) covers
// origin + [i, i+1) * resolution (and likewise j, k).
//
// Thread-safety: const methods may run concurrently; anything that mutates
// needs exclusive access.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/status/statusor.h"
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/geometry.h"
#include "core/snapshot_codec.h"

namespace predrecon {

struct VoxelMapOptions {
  double resolution_m = 0.1;
  // The region mapped, metres. Default: the paper's 45 x 45 x 23 m map.
  Bounds3d bounds_m = Bounds3d(Eigen::Vector3d(-22.5, -22.5, 0.0), Eigen::Vector3d(22.5, 22.5, 23.0));
  int block_size_vox = 8;
  // Occupancy model (probabilities; the map stores their log-odds).
  double p_hit = 0.65;
  double p_miss = 0.35;
  double p_clamp_min = 0.12;
  double p_clamp_max = 0.90;
  double p_occupied = 0.80;  // occupied at or above this
  // Two observations of a surface voxel count as distinct viewpoints when the
  // cameras were at least this far apart, or saw the voxel from directions at
  // least this many radians apart.
  double distinct_view_distance_m = 1.0;
  double distinct_view_angle_rad = 15.0 * M_PI / 180.0;
  // At most this many distinct viewpoints are kept per voxel (the count saturates).
  int max_views_per_voxel = 8;

  absl::Status Validate() const;
};

// Occupancy state of a voxel (same values as v1::VoxelState).
using VoxelState = VoxelStateCode;

class VoxelMap {
 public:
  struct Block;  // voxel data of one block (below)
  // INVALID_ARGUMENT for bad options (the field named) or a map too large
  // for the block table (more than 2^24 possible blocks).
  static absl::StatusOr<VoxelMap> Create(const VoxelMapOptions& options);
  VoxelMap(VoxelMap&&) noexcept;
  VoxelMap& operator=(VoxelMap&&) noexcept;
  ~VoxelMap();

  const VoxelMapOptions& options() const { return options_; }
  double resolution() const { return options_.resolution_m; }
  const Eigen::Vector3d& origin() const { return origin_m_; }
  const Eigen::Vector3i& dims_vox() const { return dims_vox_; }
  int block_size() const { return options_.block_size_vox; }

  // --- Indexing -----------------------------------------------------------
  Eigen::Vector3i VoxelIndex(const Eigen::Vector3d& p_m) const {
    return FloorToCell((p_m - origin_m_) * inv_resolution_);
  }
  Eigen::Vector3d VoxelCenter(const Eigen::Vector3i& v) const {
    return origin_m_ + (v.cast<double>().array() + 0.5).matrix() * options_.resolution_m;
  }
  bool InMap(const Eigen::Vector3i& v) const {
    return (v.array() >= 0).all() && (v.array() < dims_vox_.array()).all();
  }
  bool InMap(const Eigen::Vector3d& p_m) const { return InMap(VoxelIndex(p_m)); }
  int64_t LinearIndex(const Eigen::Vector3i& v) const {
    return v.x() + int64_t{dims_vox_.x()} * (v.y() + int64_t{dims_vox_.y()} * v.z());
  }
  Eigen::Vector3i FromLinear(int64_t i) const {
    return {static_cast<int>(i % dims_vox_.x()), static_cast<int>((i / dims_vox_.x()) % dims_vox_.y()),
            static_cast<int>(i / (int64_t{dims_vox_.x()} * dims_vox_.y()))};
  }

  // --- Queries ------------------------------------------------------------
  // Unknown outside the map and in unallocated blocks.
  VoxelState State(const Eigen::Vector3i& v) const;
  // State() for runs of nearby voxels (ray walks, neighbourhoods): remembers
  // the last block it looked up. The same answers as State(); one per thread.
  class StateReader {
   public:
    explicit StateReader(const VoxelMap& map) : map_(map) {}
    inline VoxelState operator()(const Eigen::Vector3i& v);

   private:
    const VoxelMap& map_;
    int64_t slot_ = -1;
    const Block* block_ = nullptr;
  };
  VoxelState State(const Eigen::Vector3d& p_m) const { return State(VoxelIndex(p_m)); }
  bool IsOccupied(const Eigen::Vector3i& v) const { return State(v) == VoxelState::kOccupied; }
  // Log-odds of a voxel; 0 when unknown.
  float LogOdds(const Eigen::Vector3i& v) const;
  // Distinct viewpoints that saw an occupied voxel (0 for others).
  int ObservationCount(const Eigen::Vector3i& v) const;
  // Unit normal of a surface voxel from the occupied voxels around it
  // (PCA), oriented toward the cameras that saw it; zero when undetermined.
  Eigen::Vector3f SurfaceNormal(const Eigen::Vector3i& v) const;

  // Every voxel in `state` (not kUnknown), as voxel indices, in ascending
  // linear block index then voxel order (deterministic).
  std::vector<Eigen::Vector3i> VoxelsInState(VoxelState state) const;
  // Calls `fn` on every voxel in `state`, in the same order, without
  // collecting them (a map's free voxels run to millions).
  void ForEachVoxelInState(VoxelState state, absl::FunctionRef<void(const Eigen::Vector3i&)> fn) const;
  // Free voxels next to unknown space (frontier), in the same order, over the
  // blocks `take_block` accepts (called once per allocated block with the
  // block's index, voxel index / block_size()): `fn(v, into_unknown)` with into_unknown the
  // sum of the unit steps from v to its unknown 6-neighbours inside the map
  // (outside the map is not unknown here).
  void ForEachFrontierVoxel(absl::FunctionRef<void(const Eigen::Vector3i&, const Eigen::Vector3i&)> fn,
                            absl::FunctionRef<bool(const Eigen::Vector3i&)> take_block) const;
  std::vector<Eigen::Vector3i> OccupiedVoxels() const { return VoxelsInState(VoxelState::kOccupied); }
  // Centres of the occupied voxels, optionally with their normals.
  PointCloud3f SurfacePoints(bool with_normals = false) const;
  int64_t allocated_blocks() const { return static_cast<int64_t>(blocks_.size()); }
  int64_t occupied_count() const { return occupied_count_; }
  // Increases with every change (integration, snapshot load).
  uint64_t version() const { return version_; }

  // --- Updates (used by integrators) ------------------------------------
  // Applies one hit or miss; returns the previous and new state through the
  // pointers. Allocates the block.
  void Update(const Eigen::Vector3i& v, bool hit, VoxelState* before, VoxelState* after);
  // Records that a camera at `camera_m` observed occupied voxel `v`; keeps it
  // when it is a new distinct viewpoint. Returns the new count.
  int AddObservation(const Eigen::Vector3i& v, const Eigen::Vector3f& camera_m);
  void BumpVersion() {
    ++version_;
    ++mutations_;
  }

  // --- Snapshots ----------------------------------------------------------
  // The map as snapshot content (states and observation counts); encode it
  // with EncodeSnapshot (snapshot_codec.h).
  SnapshotContent ToSnapshotContent() const;
  // The blocks whose content (states, counts) may have changed since the
  // call that returned `mark` in `next_mark` (0: since the map was made, so
  // every block: the whole map), as content without a base (the caller sets
  // it): with them put into the content of that time (ApplySnapshotDelta),
  // ToSnapshotContent() now. A block allocated since counts as changed.
  // Costs the changed blocks, not the map: a drone's snapshot delta.
  SnapshotContent ChangedBlocksContent(uint64_t mark, uint64_t* next_mark);
  // A map from decoded snapshot content: occupied voxels at the occupied
  // threshold's log-odds, free ones at the clamp minimum, the counts kept
  // (without the viewpoints themselves). INVALID_ARGUMENT when the content's
  // block size differs from the options' or the grid does not fit, or it is
  // a delta.
  static absl::StatusOr<VoxelMap> FromSnapshotContent(const SnapshotContent& content,
                                                      VoxelMapOptions options = {});
  // This map becomes FromSnapshotContent(content) (default options), reusing
  // its blocks instead of allocating a new map: true when done. False, the
  // map unchanged, when the content's grid differs or it lacks a block this
  // map holds (a map only grows, so a drone's next snapshot holds them all).
  bool ReloadSnapshotContent(const SnapshotContent& content);
  // The delta's blocks put into this map, which must hold the delta's base as
  // loaded and untouched since (ReloadSnapshotContent, FromSnapshotContent or
  // an earlier delta at the base's map_version): true when done, this map
  // then the whole map the delta stands for. False, the map unchanged, when
  // `delta` is none, its grid differs, or the map is not at its base.
  bool ApplySnapshotDelta(const SnapshotContent& delta);

  // --- Low-level access for integrators (hot loops) -----------------------
  struct Views;  // distinct viewpoints of one surface voxel
  // The block holding voxel `v` (in map), or null if unallocated.
  const Block* FindBlock(const Eigen::Vector3i& v) const;

 private:
  VoxelMap() = default;
  Block* GetOrAllocateBlock(const Eigen::Vector3i& v);
  // The same, safe to call from several threads at once (integrators).
  Block* GetOrAllocateBlockConcurrent(int64_t slot);
  Block* AllocateBlockLocked(int64_t slot);
  int VoxelInBlock(const Eigen::Vector3i& v) const {
    const int m = options_.block_size_vox - 1;
    const int s = block_shift_;
    return (v.x() & m) | ((v.y() & m) << s) | ((v.z() & m) << (2 * s));
  }
  int64_t BlockSlot(const Eigen::Vector3i& v) const {
    const int s = block_shift_;
    return (v.x() >> s) + int64_t{block_dims_.x()} * ((v.y() >> s) + int64_t{block_dims_.y()} * (v.z() >> s));
  }
  const Views* FindViews(const Eigen::Vector3i& v) const;
  // Calls fn(first voxel, block) on the allocated blocks take_block accepts
  // (with the block's index), in ascending slot order.
  void ForEachBlock(absl::FunctionRef<bool(const Eigen::Vector3i&)> take_block,
                    absl::FunctionRef<void(const Eigen::Vector3i&, const Block&)> fn) const;
  // Writes the content's blocks (FromSnapshotContent, ReloadSnapshotContent).
  // `incremental`: the map holds the last load untouched since, and blocks
  // whose states and counts are unchanged are skipped.
  void LoadSnapshotBlocks(const SnapshotContent& content, bool incremental);
  // The content's distinct-view thresholds, the defaults where it has none
  // (ReloadSnapshotContent, ApplySnapshotDelta: as FromSnapshotContent with default options).
  void TakeDistinctViewThresholds(const SnapshotContent& content);
  // Snapshot content of the blocks `take` accepts (by Block).
  SnapshotContent SnapshotContentOf(absl::FunctionRef<bool(const Block&)> take) const;
  // Marks a block's content changed (safe from several integrator threads).
  inline void MarkChanged(Block* block) const;

  VoxelMapOptions options_;
  Eigen::Vector3d origin_m_ = Eigen::Vector3d::Zero();
  double inv_resolution_ = 10.0;
  Eigen::Vector3i dims_vox_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i block_dims_ = Eigen::Vector3i::Zero();
  int block_shift_ = 3;
  float l_hit_ = 0, l_miss_ = 0, l_min_ = 0, l_max_ = 0, l_occ_ = 0;
  std::vector<int32_t> block_table_;            // slot -> index into blocks_, -1 if none
  std::vector<std::unique_ptr<Block>> blocks_;  // allocation order; capacity = slots, never reallocated
  std::unique_ptr<absl::Mutex> allocation_mu_;
  std::vector<int64_t> block_slots_;            // slot of each block in blocks_
  std::unique_ptr<struct ViewTable> views_;
  int64_t occupied_count_ = 0;
  bool cameras_recorded_ = false;  // AddObservation has kept a camera position (maps from snapshots keep none)
  uint64_t version_ = 0;
  // Block::changed_at of changes now; ChangedBlocksContent moves it on.
  uint64_t change_clock_ = 1;
  uint32_t stamp_ = 0;  // integration frame counter (Block::stamp)
  // Changes other than snapshot loads (Update, AddObservation, BumpVersion),
  // and their number at the end of the last load (none: max).
  uint64_t mutations_ = 0;
  uint64_t loaded_at_ = ~uint64_t{0};
  std::vector<std::vector<uint16_t>> loaded_counts_;  // per block index: its counts as last loaded

  friend class DepthIntegrator;
  friend class Esdf;
};

// Voxel data of one block (structure of arrays, voxel index x fastest).
struct VoxelMap::Block {
  std::vector<float> log_odds;     // valid where state != kUnknown
  std::vector<uint8_t> state;      // VoxelState
  std::vector<uint32_t> stamp;     // last integration frame that touched the voxel
  std::vector<uint8_t> hit;        // 1 once a ray has ended in the voxel (DepthIntegrator)
  // VoxelMap::change_clock_ when a state or count in it last changed (or
  // when it was allocated); written with relaxed atomic stores.
  uint64_t changed_at = 0;
};

inline void VoxelMap::MarkChanged(Block* block) const {
  __atomic_store_n(&block->changed_at, change_clock_, __ATOMIC_RELAXED);
}

inline VoxelState VoxelMap::StateReader::operator()(const Eigen::Vector3i& v) {
  if (!map_.InMap(v)) return VoxelState::kUnknown;
  const int64_t slot = map_.BlockSlot(v);
  if (slot != slot_) {
    slot_ = slot;
    const int32_t index = map_.block_table_[slot];
    block_ = index < 0 ? nullptr : map_.blocks_[index].get();
  }
  return block_ == nullptr ? VoxelState::kUnknown : static_cast<VoxelState>(block_->state[map_.VoxelInBlock(v)]);
}

}  // namespace predrecon
