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

#include "absl/status/status.h"
#include "core/esdf.h"
#include "core/stop_condition.h"
#include "core/voxel_map.h"

namespace predrecon::planner {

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

class PathFinder {
 public:
  // Borrows the map and the ESDF, which must outlive the finder.
  PathFinder(const VoxelMap* map, const Esdf* esdf, PathOptions options = {});

  bool Traversable(const Eigen::Vector3d& p_m) const;
  // Inside the known-free ball (PathOptions::known_free_radius_m), where unknown space is not free.
  bool MustBeKnown(const Eigen::Vector3d& p_m) const;
  static constexpr double kKnownFreeExempt_m = 0.3;
  // Whether every point of the segment (sampled at half a voxel) is traversable.
  bool SegmentFree(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m) const;

  PathResult FindPath(const Eigen::Vector3d& start_m, const Eigen::Vector3d& goal_m,
                      const StopCondition& stop = {}) const;

  const PathOptions& options() const { return options_; }

 private:
  const VoxelMap* map_;
  const Esdf* esdf_;
  PathOptions options_;
};

}  // namespace predrecon::planner
