// The planner's trajectory stage (the paper's Section V-C, after Zhou et al.
// 2019, "Robust and efficient quadrotor trajectory generation for fast
// autonomous flight"): a local path (a few 4-DoF waypoints, the camera poses
// the local planner wants) becomes a safe, smooth, dynamically feasible,
// near-minimum-time uniform B-spline of position and a 1-D B-spline of yaw,
// checked against the map.
//
// Method. SplineFromWaypoints (bspline.h) gives the initial splines: the
// polyline time-parameterised at the limits and sampled at knots about
// control_spacing_m apart. The position control points (all but the first and
// last `degree`, which hold the start state and a rest state at the goal) then
// minimise, by L-BFGS with an Armijo backtracking line search,
//   J = w_s J_s + w_c J_c + w_f (J_v + J_a) + w_w J_w,
//   J_s = sum_i |Q_{i+3} - 3 Q_{i+2} + 3 Q_{i+1} - Q_i|^2       (jerk smoothness)
//   J_c = sum over curve samples of max(0, d_des - d)^2
//         + w_hard max(0, d_safe + buffer - d)^2              (ESDF clearance d)
//   J_v = sum_i max(0, |V_i|^2 / v_max^2 - 1)^2,  V_i the velocity control points
//   J_a = sum_i max(0, |A_i|^2 / a_max^2 - 1)^2,  A_i the acceleration ones
//   J_w = sum over interior waypoints k of |C(t_k) - P_k|^2   (pass the viewpoints)
// (Zhou et al.'s smoothness, collision and feasibility terms; by the convex
// hull property, |V_i| <= v_max for all i bounds the speed everywhere). The yaw
// control points minimise the same smoothness, a yaw-rate feasibility term and
// the attraction to the waypoint yaws. Time: the knot span starts at the
// time-parameterisation's (the fastest the limits allow on the polyline) and
// after each optimisation is rescaled by k = max(v / v_max, sqrt(a / a_max),
// yaw rate / yaw_rate_max) measured on the curve (stretched when a limit is
// exceeded, shrunk when all are slack: the minimum-time span for that shape),
// then re-optimised, a bounded number of rounds; a last pure rescaling makes
// the limits hold. The whole optimisation is capped by a time budget (5 ms by
// default, the paper's stage took 3.7 ms) and the caller's StopCondition.
//
// Validation. The result is sampled every validation_period_s: every sample
// must be within the limits (1 % tolerance), and every sample and the segment
// between consecutive samples traversable as PathFinder (astar.h) defines it
// (in the map, not occupied, known free unless unknown_is_free, ESDF clearance
// >= clearance_m). The summary says which, and where it first failed.
//
// Thread-safety: reads the map and the ESDF only; concurrent calls are safe
// while neither is being updated.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "core/esdf.h"
#include "core/geometry.h"
#include "core/stop_condition.h"
#include "core/voxel_map.h"
#include "planner_service/astar.h"
#include "planner_service/trajectory/bspline.h"

namespace predrecon::planner {

// What to optimise: a local path in the world frame and the map it must stay safe in.
struct TrajectoryProblem {
  // Start (the drone's current pose) first, goal last; positions in metres,
  // yaws in radians (any branch: they are unwrapped along the path).
  std::vector<Pose4> waypoints;
  StartState start;  // velocity, acceleration, yaw rate at the start
  // Borrowed; must outlive the call. The ESDF must belong to the map.
  const VoxelMap* map = nullptr;
  const Esdf* esdf = nullptr;
  DynamicLimits limits;
  // Safety margin: every point of the trajectory at least this far from
  // obstacles (ESDF, metres); <= the ESDF's max_distance_m.
  double clearance_m = 0.5;
  // Desired clearance (soft), metres; >= clearance_m.
  double desired_clearance_m = 0.8;
  // The clearance the final check demands (a collision below it), metres;
  // 0: clearance_m. The optimisation still aims at clearance_m and
  // desired_clearance_m; this only decides what is rejected, so a trajectory
  // that bends 0.1 m inside the margin in a narrow place is not thrown away.
  double validation_clearance_m = 0.0;
  // May the trajectory cross unknown space? (as PathOptions::unknown_is_free)
  bool unknown_is_free = false;
  // Unknown space is not free within this distance of the start (the drone),
  // as PathOptions::known_free_radius_m; 0: no such ball.
  double known_free_radius_m = 0.0;
  // Optional: space the trajectory may not enter besides the map's
  // obstacles (the internal space S_I), as PathOptions::forbidden.
  std::function<bool(const Eigen::Vector3d&)> forbidden;
  // Steep climbs and descents into unknown space next to the building, as
  // PathOptions::blind (checked along the curve's own direction).
  BlindMoves blind;

  // INVALID_ARGUMENT naming the first bad field.
  absl::Status Validate() const;
};

struct TrajectoryOptions {
  // Initial splines: degrees, control spacing, corner slow-down (bspline.h).
  WaypointSplineOptions spline;
  // Cost weights (dimensionless: the terms are in metres^2 or normalised).
  double smoothness_weight = 1.0;
  double clearance_weight = 10.0;
  // Extra weight on clearance below clearance_m + clearance_buffer_m.
  double hard_clearance_weight = 10.0;
  double clearance_buffer_m = 0.1;
  double feasibility_weight = 10.0;
  // Waypoint attraction: the waypoints are the camera poses the planner wants;
  // 100 keeps the trajectory within a few centimetres and a few hundredths of
  // a radian of them on typical local paths (10: ~0.13 m, 30: ~0.05 m mean).
  double waypoint_weight = 100.0;
  double yaw_smoothness_weight = 1.0;
  double yaw_feasibility_weight = 10.0;
  double yaw_waypoint_weight = 100.0;
  // Clearance is evaluated at this many points per segment (u = i / count).
  int clearance_samples_per_segment = 2;

  // L-BFGS, per optimisation run.
  int lbfgs_memory = 8;
  int max_iterations = 100;
  // Wall-clock budget of the optimisation (all rounds), from the call's start;
  // > 0 (InfiniteDuration(): none, the default: the iteration counts bound
  // the work and the result does not depend on load). Re-timing and
  // validation run after it.
  absl::Duration time_budget = absl::InfiniteDuration();
  // Optimisation rounds after the first one, each after a re-timing.
  int max_retime_rounds = 3;
  // Re-time only when a ratio is off by more than this (relative); > 0.
  double retime_tolerance = 0.02;
  // Shrink the knot span when every limit is slack (minimum time); else only stretch.
  bool shrink_to_limits = true;

  // Validation: sampling period, seconds, and the tolerance on the limits.
  double validation_period_s = 0.05;
  double limit_tolerance = 0.01;
  // Period of the sampled form (TrajectoryResult::samples), seconds.
  double sample_period_s = 0.1;

  // INVALID_ARGUMENT naming the first bad field.
  absl::Status Validate() const;
};

enum class TrajectoryStatus {
  kOk,          // within the limits and traversable everywhere
  kInfeasible,  // traversable, but a limit is exceeded (best effort)
  kCollision,   // some point is not traversable (occupied, unknown, too close, outside the map)
  kFailed,      // no trajectory (numerical failure); `trajectory` is empty
};
const char* TrajectoryStatusName(TrajectoryStatus status);

// Why the optimisation ended.
enum class TrajectoryTermination {
  kConverged,       // the last run converged (gradient or cost)
  kIterationLimit,  // the last run hit max_iterations
  kStalled,         // the line search found no decrease
  kTimeBudget,      // options.time_budget ran out (cut short)
  kStopCondition,   // the caller's StopCondition fired (cut short)
};
const char* TrajectoryTerminationName(TrajectoryTermination termination);

struct TrajectorySummary {
  TrajectoryStatus status = TrajectoryStatus::kFailed;
  TrajectoryTermination termination = TrajectoryTermination::kConverged;
  // The budget or the StopCondition ended the optimisation early; the
  // trajectory is still re-timed and validated (status says whether it is usable).
  bool cut_short = false;
  // The first collision is unknown space inside the known-free ball
  // (TrajectoryProblem::known_free_radius_m): space the drone has not seen.
  bool unseen_near_start = false;
  // Why status is not kOk (the failed check, its time and position); else empty.
  std::string message;
  // Time (from the start) and position of the first failed check; -1 and
  // zero when none.
  double failure_time_s = -1.0;
  Eigen::Vector3d failure_position_m = Eigen::Vector3d::Zero();

  int iterations = 0;                 // L-BFGS iterations, position and yaw, all rounds
  int evaluations = 0;                // cost evaluations
  int rounds = 0;                     // optimisation rounds run (0 when stopped at once)
  double initial_cost = 0.0;          // position cost of the initial splines
  double final_cost = 0.0;            // position cost at the end of the last round
  double time_ms = 0.0;               // the whole call
  double optimization_time_ms = 0.0;  // the L-BFGS runs

  int num_control_points = 0;
  double knot_span_s = 0.0;
  double initial_duration_s = 0.0;  // of the initial splines
  double duration_s = 0.0;
  // Measured on the validation samples.
  double max_velocity_mps = 0.0;
  double max_acceleration_mps2 = 0.0;
  double max_yaw_rate_radps = 0.0;
  double min_clearance_m = 0.0;  // ESDF (interpolated), capped at its max_distance_m
  // Distance from each waypoint to the trajectory at its time, the largest;
  // and the same for yaw (radians).
  double max_waypoint_error_m = 0.0;
  double max_waypoint_yaw_error_rad = 0.0;
  // The re-timing ran away or the control points are not finite (status kFailed).
  bool diverged = false;
  // 1, or the share of the start acceleration planned from: after a
  // divergence from all of it, the optimisation runs again from half of it,
  // then from none (OptimizeTrajectory).
  double start_acceleration_scale = 1.0;
};

struct TrajectoryResult {
  SplineTrajectory trajectory;           // empty when status is kFailed
  std::vector<double> waypoint_times_s;  // when the trajectory passes each waypoint
  SampledTrajectory samples;             // every options.sample_period_s
  TrajectorySummary summary;
  // Safe to fly: ok (within limits, traversable).
  bool ok() const { return summary.status == TrajectoryStatus::kOk; }
};

// Optimises the local path of `problem` into a trajectory (see the top of the
// file). Errors: INVALID_ARGUMENT for bad options or a bad problem (fewer than
// 2 waypoints, non-finite values, no map or ESDF, clearance beyond the ESDF's
// range, a path needing more than options.spline.max_segments segments).
// Everything else — a collision, exceeded limits, the budget or the stop
// condition — comes back in the summary with the best trajectory found. When
// `stop` has already fired, the initial splines come back re-timed and
// validated (a fraction of a millisecond), marked kStopCondition. When the
// optimisation diverges from the start state's acceleration, it is run again
// from half of it, then from none (summary.start_acceleration_scale).
// Time: O(segments) per cost evaluation; bounded by the budget, plus the
// validation (O(duration / validation_period_s + path length / voxel)).
absl::StatusOr<TrajectoryResult> OptimizeTrajectory(const TrajectoryProblem& problem, const TrajectoryOptions& options,
                                                    const StopCondition& stop = StopCondition());

// A trajectory that is safe for a while and then not (a kCollision result:
// further on it meets S_I, an obstacle, or unknown space a blind climb may
// not enter) cut to what can be flown: its samples up to kPrefixMargin_s
// before the first failed check, then a straight stop along the last velocity
// at `decel_mps2`, every step of which `segment_free` accepts. The result is
// kOk with only samples (its spline still goes on: the caller sends samples
// only) and a message that says so. Returns false and leaves `r` as it was
// when less than kMinPrefix_s would be left or the stop is not free.
inline constexpr double kPrefixMargin_s = 2.0;
inline constexpr double kMinPrefix_s = 3.0;
bool CutToSafePrefix(TrajectoryResult* r, double decel_mps2,
                     const std::function<bool(const Eigen::Vector3d&, const Eigen::Vector3d&)>& segment_free);

}  // namespace predrecon::planner
