// Collision-free paths through the volumetric map (the L(P_i, P_j) of the
// paper's motion cost c_g, Eq. 5, and the local planner's connections).
//
// A point is traversable when its voxel is inside the map and known free (or
// unknown, when allowed) and the ESDF clearance there is at least
// `clearance_m`. FindPath first tries the straight segment; otherwise it runs
// A* over a grid of `grid_step_vox` voxels (26-connected, Euclidean
// heuristic), then shortens the result by string pulling. The search is
// bounded by an expansion cap (and, when asked, a time budget) and a StopCondition, and says
// why it ended.
//
// Thread-safety: FindPath only reads the map and the ESDF; concurrent calls
// are safe while neither is being updated.
#pragma once

#include <functional>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "core/esdf.h"
#include "core/stop_condition.h"
#include "core/voxel_map.h"

namespace predrecon::planner {

// Moves that do not see where they go. The depth camera has a fixed pitch
// and is yawed along the heading where the path crosses unknown space, so a
// move rising steeper than the top of its field of view (or falling steeper
// than its bottom) flies into space the drone will never have seen when it
// gets there: unknown space counted as free because "the drone will see it
// first" (FUEL's rule) is not free for such a move. Where nothing has been
// seen near it, a blind move may still cross unknown space (open sky away
// from the building); next to the building, where an eave, a cone roof or a
// balcony may hang over the drone unseen, it may not.
struct BlindMoves {
  // Rise over horizontal run: the camera sees ahead up to max_rise_tan above
  // the horizontal and down to max_drop_tan below it (both >= 0); +inf: every
  // move sees where it goes.
  double max_rise_tan = std::numeric_limits<double>::infinity();
  double max_drop_tan = std::numeric_limits<double>::infinity();
  // Where unknown space is not free for a blind move (e.g. within a metre or
  // two of known structure); empty: the rule is off.
  std::function<bool(const Eigen::Vector3d&)> near_structure;
  bool enabled() const { return static_cast<bool>(near_structure); }
  // Whether a move along `d` is blind.
  bool IsBlind(const Eigen::Vector3d& d) const;
};

// BlindMoves of a depth camera with this pitch and vertical field of view
// (radians; 3 degrees inside each edge count as blind), with "near structure"
// where a known obstacle lies within the ESDF's range (1 m) of the point, of
// points 0.6 m beside it, or of the same points further down the column to
// 1 m above the ground at `ground_m`: about 1.2-1.6 m horizontally, from 1 m
// above the point down. A wall seen up to 4 m goes on unseen above it: a
// blind climb beside it hit it at 8 m. Borrows the map and the ESDF.
BlindMoves BlindMovesOfCamera(double pitch_rad, double vfov_rad, double ground_m, const VoxelMap* map,
                              const Esdf* esdf);

struct PathOptions {
  double clearance_m = 0.5;     // minimum ESDF distance along the path
  bool unknown_is_free = false; // may the path cross unknown space?
  // ... except within known_free_radius_m of known_free_center_m (the
  // drone: what it will fly through before it can see more must be known
  // free); 0: no such ball. The ball's innermost 0.3 m is exempt (the
  // drone's own voxel may not have been seen).
  Eigen::Vector3d known_free_center_m = Eigen::Vector3d::Zero();
  double known_free_radius_m = 0.0;
  // Optional: space no path may enter besides the map's obstacles (the
  // predicted building's internal space S_I).
  std::function<bool(const Eigen::Vector3d&)> forbidden;
  // Steep moves into unknown space next to the building (BlindMoves); only
  // with unknown_is_free.
  BlindMoves blind;
  int grid_step_vox = 2;        // A* grid spacing in voxels (1 = full resolution)
  // Per query: a count of expanded cells, so the same query gives the same
  // answer on any machine and load; an optional wall-clock budget on top
  // (infinite by default: a finite one makes results depend on load).
  int max_expansions = 20000;
  double time_budget_ms = std::numeric_limits<double>::infinity();
  absl::Status Validate() const;
};

enum class PathStatus {
  kStraight,      // the straight segment is free
  kFound,         // A* found a path
  kNoPath,        // the search space is exhausted: no path exists at this clearance
  kOutOfBudget,   // time, expansions or the stop condition ended the search
  kStartBlocked,  // the start is not traversable
  kGoalBlocked,   // the goal is not traversable
};

const char* PathStatusName(PathStatus status);

struct PathResult {
  PathStatus status = PathStatus::kNoPath;
  std::vector<Eigen::Vector3d> waypoints_m;  // start ... goal; empty unless found
  double length_m = 0.0;                     // polyline length; +inf when not found
  int expansions = 0;
  bool found() const { return status == PathStatus::kStraight || status == PathStatus::kFound; }
};

class PathFinder;

// What A* learnt about the moves of one start's grid, for the next search
// from the same start (a cost matrix's row): whether each of a cell's 26
// moves is open (the cell it enters traversable, not blind-unknown for the
// move, and the segment free). Those depend on the start, the cell and the
// direction only, so a search that uses them finds the same path with the
// same expansions; they are forgotten when the start or the finder changes.
// One per thread.
class PathSearchCache {
 public:
  // Cells with a move known, from the searches since the start last changed.
  std::size_t cells() const { return moves_.size(); }

 private:
  friend class PathFinder;
  const PathFinder* finder_ = nullptr;
  Eigen::Vector3d start_m_ = Eigen::Vector3d::Zero();
  absl::flat_hash_map<int64_t, uint64_t> moves_;  // per cell: bit n move n known, bit 32 + n open
};

class PathFinder {
 public:
  // Borrows the map and the ESDF, which must outlive the finder.
  PathFinder(const VoxelMap* map, const Esdf* esdf, PathOptions options = {});

  bool Traversable(const Eigen::Vector3d& p_m) const;
  // Traversable for a move along `direction_m` (any length): a blind move
  // (BlindMoves) may not enter unknown space near structure.
  bool Traversable(const Eigen::Vector3d& p_m, const Eigen::Vector3d& direction_m) const;
  // Whether `p_m` is unknown space where a blind move may not go (never
  // within kKnownFreeExempt_m of known_free_center_m, the drone).
  bool BlindUnknown(const Eigen::Vector3d& p_m) const;
  // Inside the known-free ball (PathOptions::known_free_radius_m), where unknown space is not free.
  bool MustBeKnown(const Eigen::Vector3d& p_m) const;
  static constexpr double kKnownFreeExempt_m = 0.3;
  // Whether every point of the segment (sampled at half a voxel) is
  // traversable for a move along it.
  bool SegmentFree(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m) const;
  // The same for a piece of a longer move along `direction_m`, which decides
  // whether it is blind (a trajectory's short steps at low speed point
  // anywhere; the move they are part of does not).
  bool SegmentFree(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m, const Eigen::Vector3d& direction_m) const;

  // With `cache` (optional), searches from the same start reuse each
  // other's move checks (PathSearchCache): the same result, less work.
  PathResult FindPath(const Eigen::Vector3d& start_m, const Eigen::Vector3d& goal_m,
                      const StopCondition& stop = {}, PathSearchCache* cache = nullptr) const;

  const PathOptions& options() const { return options_; }

 private:
  // SegmentFree() where Traversable(a_m) is already known to be true (the
  // first sample is a_m itself: only its blind test is left).
  bool SegmentFreeFrom(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m, const Eigen::Vector3d& direction_m,
                       bool a_traversable) const;

  const VoxelMap* map_;
  const Esdf* esdf_;
  PathOptions options_;
};

}  // namespace predrecon::planner
