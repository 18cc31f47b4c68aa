// The global coverage tour (Section V-A of the paper): the motion cost c_g
// between viewpoints (Eq. 5: path length / v_max + yaw change / omega),
// the global-consistency cost c_GC of the first move (Eq. 7: the angle
// between the direction to a viewpoint and the last global direction), the
// matrix Upsilon_G of Eq. (9) with beta1 and beta2 on the start row and free
// returns to the start, solved as an open ATSP from the current pose.
//
// Path lengths: the straight segment when it is free. For the other pairs,
// first the shortest chain of free straight segments through other nodes
// (Floyd-Warshall over the free segments: a flyable path, at most as short
// as the best one), then A* (astar.h) for the pairs no chain connects, while
// `path_search_expansions` last for all of them together, each path found
// joining the chains; A* searches around a large building rarely end within
// their own budget, so chaining first is what keeps the matrix fast. Pairs
// left without a path cost `unreachable_cost_s`.
//
// Thread-safety: a pure function over a borrowed, read-only PathFinder.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "core/stop_condition.h"
#include "planner_service/astar.h"
#include "planner_service/tsp/atsp.h"

namespace predrecon::planner {

struct GlobalTourOptions {
  double beta1 = 1.0;            // weight of c_g on the start row
  double beta2 = 5.0;            // weight of c_GC on the start row
  double v_max_mps = 0.85;
  double yaw_rate_radps = 0.5;   // omega
  bool consistency_cost = true;  // c_GC on (the paper's method) or off (ablation)
  // Cost of a pair that has no path (keeps the matrix finite; such a move is
  // taken only when nothing else is left).
  double unreachable_cost_s = 1e4;
  // All A* searches of one matrix together, in expanded cells (each query
  // also stops at its PathOptions::max_expansions): once they are spent, the
  // remaining blocked pairs count as unreachable. A count, not a time, so the
  // matrix is the same under any load.
  int64_t path_search_expansions = 100000;
  // Paths A* finds join the chains: a pair they chain by its turn is not
  // searched (its length: the chain's), except the current pose's pairs,
  // which are always searched (the next view is flown to directly). Off: every pair without a chain of
  // free segments is searched while the budget lasts (the offline planner,
  // whose budget is large and which wants each pair's own path).
  bool chain_found_paths = true;
  AtspOptions atsp;
  // Threads for the straight-segment checks of the matrix (the caller's
  // among them); the matrix is the same whatever the count.
  int threads = 1;
  absl::Status Validate() const;
};

struct GlobalTour {
  std::vector<int> order;  // viewpoint indices in visiting order (the first is the next best view)
  Eigen::MatrixXd costs;   // Upsilon_G, (N + 1) x (N + 1), node 0 = the current pose
  AtspSummary atsp;
  int path_queries = 0;    // A* searches run (straight segments excluded)
  // Searches run beside others (threads > 1) whose result went unused: a path
  // found by one before them joined their pair, or the budget ran out first.
  int path_searches_dropped = 0;
  int chained_pairs = 0;   // pairs joined by a chain through other nodes (free segments, paths found)
  int unreachable_pairs = 0;
  double cost_matrix_ms = 0.0;
  double atsp_ms = 0.0;
};

// c_g of Eq. (5) for two poses, given the path length between them.
double MotionCost(double path_length_m, double yaw_a_rad, double yaw_b_rad, const GlobalTourOptions& options);

// Eq. (7): the angle between (p - current) and the last global direction;
// 0 when there is no last direction.
double ConsistencyCost(const Eigen::Vector3d& current_m, const Eigen::Vector3d& viewpoint_m,
                       const Eigen::Vector3d& last_direction);

absl::StatusOr<GlobalTour> PlanGlobalTour(const Pose4& current, const Eigen::Vector3d& last_direction,
                                          const std::vector<Pose4>& viewpoints, const PathFinder& paths,
                                          const GlobalTourOptions& options, const StopCondition& stop = {});

}  // namespace predrecon::planner
