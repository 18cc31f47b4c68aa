// Offline coverage planning with full knowledge of the building (issue 17,
// docs/offline.md): the shortest flight we can find that captures a known
// surface for multi-view stereo. In the spirit of FC-Planner and the paper's
// prior-based CAPP baseline, in four steps:
//
//  1. Candidate views. Seeds are the surface samples thinned to one per
//     seed_spacing_m cell. Around each seed, views look straight at it from
//     view_distances_m along directions spread about its normal (azimuths
//     about the normal's horizontal part, all round for a roof; elevations
//     inside the capture camera's vertical field of view at its mounting
//     pitch), with the yaw that centres the seed. A view is a *pair*: two
//     capture poses a short sideways baseline apart at the same yaw (the
//     drone flies that segment), sized so a point at the seed's distance is
//     seen from directions min_triangulation_angle_rad apart. Both poses and
//     the segment must be admissible: inside the flight bounds, above the
//     minimum height, clearance_m from the surface, and on the outside (the
//     view sees its own seed).
//  2. Visibility, with the mission's coverage model: a pair covers a sample
//     when both poses see it in the frustum, within range, at an incidence
//     angle of at most max_incidence_angle_rad, unoccluded in the map, and
//     the two sight lines are at least min_triangulation_angle_rad apart.
//  3. Set cover: lazy greedy (the pair covering the most still uncovered
//     target samples, ties by index), until no pair adds min_gain samples;
//     then redundant pairs are dropped (last picked first). The greedy's
//     tail (views adding a few samples each) is tried without: the images
//     taken on the way between views often cover those samples, and the
//     shortest flight that keeps the flown coverage is chosen.
//  3b. Refinement: with the views toured, each in turn is dropped, or
//     swapped for the candidate at the least detour between its neighbours
//     in the tour, when the flown coverage model (the images along straight
//     legs, not only the pairs) keeps up: it may lose samples at the rate a
//     tail view must bring them per metre. Toured again, a few rounds.
//  4. The tour and the flight: the chosen views ordered by our ATSP solver
//     over real path costs (PlanGlobalTour: A* around the building, Eq. 5
//     motion cost), each pair's segment entered from its nearer end; legs
//     are A* paths (clearance from the map). The timing stops at every
//     vertex of the polyline (a trapezoidal speed profile per segment,
//     slowed where the yaw turn needs longer), so the drone flies exactly
//     the collision-checked polyline within v_max, a_max and the yaw rate.
//
// Deterministic: the same input gives the same plan on any machine and load
// (counts, not times, bound every search; the result does not depend on the
// thread count).
//
// Frames and units: world W (z up), metres, seconds, radians.
// Thread-safety: PlanOfflineCoverage is reentrant; it only reads the map.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/camera.h"
#include "core/esdf.h"
#include "core/geometry.h"
#include "core/stop_condition.h"
#include "core/voxel_map.h"
#include "planner_service/astar.h"
#include "planner_service/global_tour.h"

namespace predrecon::v1 {
class CoveragePlan;
class MissionConfig;
}  // namespace predrecon::v1

namespace predrecon::planner {

struct OfflinePlannerOptions {
  // Candidate views.
  double seed_spacing_m = 1.5;
  std::vector<double> view_distances_m = {3.5, 5.5, 8.0};
  int azimuth_samples = 3;                            // about a wall's normal ...
  double azimuth_half_span_rad = 40.0 * M_PI / 180.0; // ... within +- this
  int roof_azimuth_samples = 8;                       // all round a roof (normal within 60 deg of up)
  int elevation_samples = 3;                          // across elevation_share of the vertical FOV
  double elevation_share = 0.7;
  // The coverage model (eval/coverage.h measures 2 views >= 5 deg apart at
  // <= 75 deg incidence; the plan asks for a margin on both).
  double min_triangulation_angle_rad = 6.0 * M_PI / 180.0;
  double max_incidence_angle_rad = 73.0 * M_PI / 180.0;
  double min_range_m = 1.0;
  double range_share = 0.9;  // of the camera's max range
  double occlusion_tolerance_m = 0.3;
  // A pair's baseline is sized by the triangulation angle (see the header),
  // and at least this long (0: no floor). The online planner's map counts two
  // views of a voxel as distinct from 1 m apart (VoxelMapOptions).
  double min_pair_baseline_m = 0.0;
  // Where a capture pose may be.
  double clearance_m = 0.8;
  double bounds_margin_m = 0.5;  // inside the flight bounds' sides and top
  // Set cover: stop when the best pair adds fewer target samples than this.
  int min_gain = 2;
  // Then the tail: the flight is also flown (in the model) without the views
  // adding fewer than each of these shares of the target samples, and the
  // shortest flight whose flown coverage (the images the capture policy
  // takes every capture_period_s along it, not only at the views) stays
  // within coverage_tolerance of the full cover's is kept.
  std::vector<double> prune_gain_shares = {0.001, 0.002, 0.004, 0.008};
  // The tail by cost (0: off): the views adding at least core_gain_share of
  // the target are the core; the rest is chosen again by newly covered
  // samples per metre of detour from the core's tour (gain / (detour +
  // tail_detour_offset_m)), while that is at least tail_share_per_m of the
  // target per metre.
  double core_gain_share = 0.004;
  double tail_share_per_m = 0.0002;
  double tail_detour_offset_m = 2.0;
  double coverage_tolerance = 0.005;
  // Refinement (0 rounds: off): each toured view is dropped when no sample
  // depends on it alone, or moved to the candidate that covers what depends
  // on it (all but refine_max_loss samples) at the least detour from its
  // neighbours in the tour, when that saves refine_min_saving_m; a blocked
  // straight leg counts refine_blocked_factor times its length.
  int refine_rounds = 3;
  int refine_max_loss = 5;
  double refine_min_saving_m = 0.2;
  double refine_blocked_factor = 1.5;
  // Judge the refinement's changes by the flown model (the images along the
  // legs) rather than by the views' pairs alone, trying the
  // refine_proposals least detours per view.
  bool refine_flown = true;
  int refine_proposals = 8;
  double capture_period_s = 0.4;  // CaptureOptions::period_s
  // Tour and legs.
  // Clearance from the config's safety margin; unknown space is free (full
  // knowledge). Offline there is time for longer searches than online.
  PathOptions path = [] {
    PathOptions p;
    p.max_expansions = 400000;
    return p;
  }();
  GlobalTourOptions tour = [] {
    GlobalTourOptions t;
    t.path_search_expansions = 50000000;
    t.chain_found_paths = false;  // each pair its own path: the budget is large, the tour wants true lengths
    t.yaw_rate_radps = 2.0;  // the tour minimises path length first: yaw turns weigh a quarter of their time
    t.atsp.max_iterations = 20000;
    return t;
  }();
  // Timing.
  double speed_share = 1.0;      // of v_max
  double sample_period_s = 0.1;  // of the sampled trajectory
  int threads = 2;
  // Progress lines (stage names and counts); null: silent.
  std::function<void(const std::string&)> log;

  absl::Status Validate() const;
};

// A chosen view pair (CoverSurface): its middle pose, the segment's ends,
// and the target samples it covers that no view chosen before it does.
struct CoverView {
  Pose4 pose;  // middle of the pair's segment
  Eigen::Vector3d pair_start_m, pair_end_m;
  std::vector<int> samples;
};

struct OfflinePlanProblem {
  const VoxelMap* map = nullptr;  // occupancy of the building (full knowledge); unknown counts as free
  const Esdf* esdf = nullptr;
  PointCloud3f surface;           // samples of the surface to cover, with outward normals
  std::vector<uint8_t> target;    // per sample, 1: must be covered; empty: all
  PinholeCamera camera;           // the capture camera
  double camera_pitch_rad = 0.0;
  double v_max_mps = 0.85;
  double a_max_mps2 = 1.0;
  double yaw_rate_radps = 0.5;
  Bounds3d flight_bounds_m;
  double min_z_m = 1.0;           // ground height + minimum flight height
  Pose4 start;                    // on the ground; the flight climbs from here
  double takeoff_height_m = 0.0;  // the climb before the tour; 0: 1 m above the minimum height
  // For planning with partial knowledge (CoverSurface, online): where no
  // capture pose or pair segment may be besides the map's occupied space
  // (e.g. the predicted building's inside), what blocks a sight line besides
  // the map's occupied voxels (e.g. the predicted surface), and views that
  // add nothing (already taken). Null: none.
  std::function<bool(const Eigen::Vector3d&)> forbidden, occluder;
  std::function<bool(const Pose4&)> taken;
  // Views to keep where they still serve (the last plan's cover, online):
  // candidates beside the sampled ones, their gain counted preferred_weight
  // times in the greedy's choice, so the cover holds from plan to plan.
  std::vector<CoverView> preferred;
  double preferred_weight = 1.0;
};

struct OfflineView {
  Pose4 pose;                     // middle of the segment
  Eigen::Vector3d pair_start_m, pair_end_m;
  int new_samples = 0;
};

struct OfflinePlan {
  std::vector<OfflineView> views;  // in visiting order
  // The sampled trajectory from t = 0 at `start`.
  double sample_period_s = 0.1;
  std::vector<Eigen::Vector3d> positions_m, velocities_mps;
  std::vector<double> yaws_rad;
  // Figures.
  int surface_samples = 0, target_samples = 0, coverable_samples = 0;
  int covered_samples = 0;        // target samples the chosen views' pairs cover
  int flown_covered_samples = 0;  // target samples the images along the whole flight cover
  int candidates = 0, unreachable_legs = 0;
  double path_length_m = 0.0, duration_s = 0.0, planning_s = 0.0;
  std::vector<uint8_t> covered;  // per surface sample, by the chosen views (or already, for non-targets)
  std::vector<uint8_t> flown_covered;  // per surface sample, by the images along the flight (or already)
};

// The problem's camera, limits and bounds from a mission config (the map,
// ESDF, surface and start are the caller's).
OfflinePlanProblem ProblemFromConfig(const v1::MissionConfig& config);

// Plans the coverage flight. INVALID_ARGUMENT for bad options or problem (no
// map, no surface, normals missing, a start outside the bounds);
// FAILED_PRECONDITION when no candidate view is admissible; DEADLINE_EXCEEDED
// or CANCELLED when `stop` says so (polled between and inside the stages: a
// plan is complete or not returned, so the answer never depends on load).
absl::StatusOr<OfflinePlan> PlanOfflineCoverage(const OfflinePlanProblem& problem,
                                                const OfflinePlannerOptions& options,
                                                const StopCondition& stop = {});

// Steps 1-3 alone (candidate pairs around the target samples, visibility,
// the greedy set cover with redundant pairs dropped), without the tour or
// the flight: the views the online planner's coverage pass tours
// (hierarchical_planner.cc). The start and limits are not read; no
// reachability flood (the map's unknown space counts as free). Views come
// in greedy order, each with the target samples it covers that no earlier
// view does.
struct SurfaceCover {
  std::vector<CoverView> views;
  std::vector<uint8_t> coverable;  // per surface sample: some admissible pair covers it
  int candidates = 0;
};
// INVALID_ARGUMENT for bad options, no map or samples without normals;
// DEADLINE_EXCEEDED or CANCELLED when `stop` says so. No admissible
// candidate is an empty cover, not an error.
absl::StatusOr<SurfaceCover> CoverSurface(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                          const StopCondition& stop = {});

// Per surface sample, whether the capture poses `views` (images taken by a
// first flight) cover it under the planner's coverage model: two views see
// it, from directions at least the triangulation angle apart. For re-flights.
std::vector<uint8_t> CoveredByViews(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                    const std::vector<Pose4>& views);

// Per surface sample, how many of `views` see it usably (frustum, range,
// incidence, sight line), at most 255.
std::vector<uint8_t> ViewsSeeing(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                 const std::vector<Pose4>& views);

// One sample per cell of `spacing_m` (the first in input order), normals kept.
PointCloud3f ThinSurface(const PointCloud3f& cloud, double spacing_m);

// The plan as the v1 message (stats, views, the sampled trajectory).
void ToProto(const OfflinePlan& plan, const OfflinePlanProblem& problem, v1::CoveragePlan* out);

}  // namespace predrecon::planner
