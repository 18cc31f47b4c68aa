// Per-drone cache of what the hierarchical planner derives from a request's
// inputs (issue 5, planner latency): the decoded VoxelMap, its ESDF, and the
// internal space S_I of the last M_P.
//
// A drone's requests come with ever newer snapshots of the same map, a few
// depth frames apart. Instead of rebuilding the ESDF from every occupied
// voxel (about 150 ms on the 45 x 45 x 23 m map), DroneMapState keeps the
// last one and the occupied voxels it was built from, finds the voxels that
// became occupied or stopped being so, and hands those to the ESDF's
// incremental update (FIESTA's insertion and deletion waves, core/esdf.h),
// whose cost grows with the volume around the changes, not with the map.
// The map itself is decoded anew from the snapshot content each time (it is
// cheap next to the ESDF), so the planner reads exactly what the request
// says; the ESDF's distances equal a rebuild's (the test checks this). The
// same snapshot (map_version and payload CRC) again reuses everything; M_P
// equal point for point reuses S_I.
//
// DroneCache holds one DroneMapState per drone, at most `capacity`, the
// least recently returned one going first. A request takes its drone's
// state out while it plans and returns it after, so two concurrent requests
// of one drone never share a state (the second builds its own).
//
// Thread-safety: DroneCache is thread-safe; a DroneMapState is not (one
// request owns it at a time).
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "core/esdf.h"
#include "core/snapshot_codec.h"
#include "core/voxel_map.h"
#include "planner_service/internal_space.h"

namespace predrecon::planner {

struct MapSyncStats {
  enum class Kind { kBuilt, kUpdated, kReused };
  Kind kind = Kind::kBuilt;
  int64_t newly_occupied = 0;
  int64_t newly_freed = 0;
  double decode_ms = 0.0;  // VoxelMap from the snapshot content
  double diff_ms = 0.0;    // the occupied voxels and their changes
  double esdf_ms = 0.0;    // rebuild or incremental update (about 0 when deferred)
};

// The occupied voxels of a snapshot, per block (ascending block index, only
// blocks with occupied voxels), as offsets within the block.
struct OccupiedVoxels {
  std::vector<int64_t> blocks;
  std::vector<uint32_t> begin;  // blocks.size() + 1 offsets into `offsets`
  std::vector<uint16_t> offsets;
  std::vector<uint16_t> counts;  // the observation count of each, as `offsets`
};
OccupiedVoxels OccupiedVoxelsOf(const SnapshotContent& content);
// `before` (a whole map's) with the blocks of `delta` (a snapshot delta on
// that map) put in: OccupiedVoxelsOf the whole map the delta stands for.
OccupiedVoxels OccupiedVoxelsWithDelta(const OccupiedVoxels& before, const SnapshotContent& delta);
// Their voxel indices of `geometry`, in order: for a decoded snapshot (blocks
// in ascending linear index), the map's OccupiedVoxels().
std::vector<Eigen::Vector3i> ListOccupied(const OccupiedVoxels& occupied, const SnapshotGeometry& geometry);
// Voxels occupied in `after` but not in `before`, and the other way round,
// as voxel indices of `geometry`.
void DiffOccupied(const OccupiedVoxels& before, const OccupiedVoxels& after, const SnapshotGeometry& geometry,
                  std::vector<Eigen::Vector3i>* newly_occupied, std::vector<Eigen::Vector3i>* newly_freed);

class DroneMapState {
 public:
  DroneMapState() = default;
  DroneMapState(const DroneMapState&) = delete;
  DroneMapState& operator=(const DroneMapState&) = delete;

  // Brings map() and esdf() to `content` (crc32: the snapshot's payload
  // CRC, 0 when unknown): nothing when it is the same snapshot again, an
  // incremental ESDF update when the grid and the ESDF options are the same
  // as last time, else a full build. A delta (content.base set) applies to
  // the map it is based on (same map_version and CRC as the last sync), and
  // updates the ESDF from its blocks alone. Errors: those of
  // VoxelMap::FromSnapshotContent and Esdf::Create (the state is then
  // empty); FAILED_PRECONDITION naming map.base for a delta on a map this
  // state does not hold (the state unchanged).
  // With `defer_esdf`, the ESDF's update (or build) is left for
  // FinishEsdf(): the map and the occupied voxels are up to date, esdf() is
  // not until then (the planner updates it beside the stages that read only
  // the map). A later Sync finishes a deferred update first.
  absl::Status Sync(const SnapshotContent& content, uint32_t crc32, const EsdfOptions& esdf_options,
                    MapSyncStats* stats = nullptr, bool defer_esdf = false);
  // The deferred ESDF update of the last Sync, if any. It reads the map and
  // writes the ESDF only: the map may be read beside it, the ESDF not.
  void FinishEsdf();
  bool esdf_pending() const { return esdf_pending_; }
  bool has_map() const { return map_ != nullptr; }
  const VoxelMap& map() const { return *map_; }
  const Esdf& esdf() const { return *esdf_; }
  // map().OccupiedVoxels(), listed once per map synced (every stage of a plan
  // that walks the surface asks for it).
  const std::vector<Eigen::Vector3i>& occupied_voxels() const { return occupied_list_; }
  // Their observation counts, in the same order (map().ObservationCount of each).
  const std::vector<uint16_t>& occupied_counts() const { return occupied_.counts; }

  // The last S_I when it was built from exactly `surface_m` with `options`; else null.
  const InternalSpace* FindInternalSpace(const std::vector<Eigen::Vector3f>& surface_m,
                                         const InternalSpaceOptions& options) const;
  void SetInternalSpace(std::vector<Eigen::Vector3f> surface_m, const InternalSpaceOptions& options,
                        InternalSpace space);

 private:
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
  SnapshotGeometry geometry_;
  double esdf_max_distance_m_ = 0.0;
  uint64_t map_version_ = 0;
  uint32_t crc32_ = 0;
  OccupiedVoxels occupied_;
  std::vector<Eigen::Vector3i> occupied_list_;
  // The ESDF's update, done now or left for FinishEsdf().
  void UpdateEsdf(std::vector<Eigen::Vector3i> newly_occupied, std::vector<Eigen::Vector3i> newly_freed, bool rebuild,
                  bool defer);
  bool esdf_pending_ = false;
  bool esdf_rebuild_ = false;
  std::vector<Eigen::Vector3i> pending_occupied_, pending_freed_;

  bool has_internal_ = false;
  std::vector<Eigen::Vector3f> internal_surface_;
  InternalSpaceOptions internal_options_;
  InternalSpace internal_;
};

class DroneCache {
 public:
  explicit DroneCache(int capacity) : capacity_(capacity) {}
  // The drone's state, taken out of the cache; null when there is none.
  std::unique_ptr<DroneMapState> Take(const std::string& drone_id);
  // Puts the state back as the most recently used; evicts the least
  // recently used beyond the capacity. A state the drone already has again
  // (a concurrent request returned first) replaces it.
  void Put(const std::string& drone_id, std::unique_ptr<DroneMapState> state);
  int size() const;

 private:
  const int capacity_;
  mutable absl::Mutex mu_;
  std::list<std::string> order_ ABSL_GUARDED_BY(mu_);  // most recent first
  struct Entry {
    std::unique_ptr<DroneMapState> state;
    std::list<std::string>::iterator place;
  };
  absl::flat_hash_map<std::string, Entry> entries_ ABSL_GUARDED_BY(mu_);
};

}  // namespace predrecon::planner
