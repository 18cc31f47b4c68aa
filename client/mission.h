// The flight client's mission loop (predrecon-fly, predrecon-ros): one drone
// flies around a building, mapping, predicting, planning and capturing, until
// the planner says the building is covered or a budget runs out. The loop
// runs against small interfaces (client/vehicle.h: the vehicle, its clock,
// depth and capture cameras, an optional evaluator); the simulator is one
// implementation (client/sim_platform.h: RunMission).
//
// The loop, in simulated (mission) time:
//  1. Take-off and an initial look: climb in front of the building and sweep
//     the camera, so the first map is not empty.
//  2. Every depth frame the depth source delivers (the simulator renders one
//     every depth_period_s) is integrated into the VoxelMap; every capture
//     (CapturePolicy) the capture camera takes an image for the dataset.
//  3. Every predict_period_s the map's surface (down-sampled to N_C points)
//     goes to SurfacePrediction.Predict. UNIMPLEMENTED or UNAVAILABLE: the
//     planner explores instead (PLAN_MODE_EXPLORATION), said once;
//     UNAVAILABLE is retried. A prediction that differs from the one the
//     current plan used triggers a replan.
//  4. A planning cycle sends the map snapshot, the prediction, the pose,
//     velocity, acceleration, last global direction and the time to
//     Planner.Plan. Replans happen every replan_period_s, on reaching the
//     local goal, when the prediction changes, and after hovering.
//  5. Compute counts as flight: the drone keeps flying its last trajectory
//     (or hovering) for the measured wall-clock time of the cycle (snapshot
//     encoding + the RPCs) before the new trajectory applies.
//  6. NO_PATH, no trajectory, or a failed call (deadline, unavailable): the
//     drone hovers for hover_before_replan_s and replans; after
//     max_failed_cycles such cycles in a row the mission stops.
//  7. At the end: the dataset (images/, manifest.csv, colmap/), report.json,
//     trajectory.csv, map.ply, prediction PLYs, pictures and the recorded
//     mission (mission.prmission, every PlanRequest with its prediction and
//     pose) in out_dir. docs/mission.md describes every file and field.
//
// Frames and units: world W (z up, metres, yaw about +z), seconds.
// Thread-safety: RunMission is reentrant (one mission per call).
#pragma once

#include <cmath>
#include <functional>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/dataset.h"
#include "client/motion.h"
#include "client/report.h"
#include "client/safety_monitor.h"
#include "client/vehicle.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "eval/options.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon::client {

class MissionServices;

// Where the coverage planner's surface M_P comes from.
enum class PriorSource {
  // SurfacePrediction.Predict on the map's surface (ours); exploration while
  // the service has no prediction.
  kPredicted,
  // The map's own surface, refreshed every predict_period_s: coverage planning
  // without a surface prediction (the "no SPM" ablation). No Predict calls.
  kObservedMap,
  // The map's surface after a predefined orbit (orbit_first), kept for the
  // rest of the mission: explore-then-exploit, as Plan3D (the paper's
  // baseline: a predefined flight for a coarse model, then the global path by
  // the same planner). No Predict calls.
  kOrbitMap,
};
const char* PriorSourceName(PriorSource source);

struct MissionOptions {
  std::string drone_id = "drone-1";
  // A name for the method flown, written into report.json and the recording
  // (e.g. "ours", "exploration"); empty: derived from the prior and the mode.
  std::string method;
  PriorSource prior = PriorSource::kPredicted;
  // Fly the predefined orbit after the take-off, before planning (required
  // by kOrbitMap, allowed with the others).
  bool orbit_first = false;
  OrbitOptions orbit;
  // An offline coverage plan's trajectory (predrecon-plan-offline, sampled
  // form from time 0) to fly instead of planning: no take-off sequence, no
  // Predict or Plan calls; the mission completes when the trajectory ends.
  // Capture, coverage, the safety monitor and the report work as in any
  // mission; a safety stop ends it (the plan is not safe in the world).
  // Needs start_pose (the plan's start); excludes orbit_first.
  std::optional<v1::Trajectory> plan;
  // Go on with the mission an interrupted run (a crash, a kill) left in
  // out_dir instead of starting one (predrecon-fly --resume=OUT): the same
  // scene, drone and config as then; see docs/reliability.md.
  bool resume = false;
  std::string out_dir = "out/mission";
  // Cameras, limits and bounds sent with every PlanRequest; see
  // MissionConfigForScene. The capture camera's field of view and range are
  // used with CaptureOptions' resolution.
  v1::MissionConfig config;
  v1::PlannerParams planner_params;

  // Budgets; 0 means none (the flight-time budget must be set).
  double max_flight_time_s = 1800.0;  // mission time from take-off
  double max_path_length_m = 2000.0;
  double max_wall_time_s = 0.0;
  int max_cycles = 0;
  int max_failed_cycles = 15;  // planning cycles in a row without a trajectory
  // A planner that cannot be reached (UNAVAILABLE, DEADLINE_EXCEEDED,
  // RESOURCE_EXHAUSTED, CANCELLED: a restart, a network drop, an overloaded
  // server) is an outage, not a planning failure: the drone holds its
  // position and the call is retried on the wall clock,
  // planner_retry_initial_s after the first failure, doubling up to
  // planner_retry_max_s (or the server's "retry after" hint when longer).
  // After planner_outage_s of wall time without an answer the mission ends
  // there, hovering. The wall clock, because the outage is in the world:
  // retries that fail at once must not use up the mission in a few seconds
  // of simulated time.
  double planner_outage_s = 60.0;
  double planner_retry_initial_s = 0.25;
  double planner_retry_max_s = 4.0;
  // Stop when, for this long (seconds of mission time; 0: never), the
  // planner's uncovered surface (PlanResponse.uncovered.total_points) has not
  // shrunk below 98 % of its smallest value and its covered surface voxels
  // have not grown beyond 100.5 % of their largest.
  double max_stall_s = 180.0;

  // Replanning.
  double replan_period_s = 8.0;
  double goal_reached_m = 0.3;          // local goal reached within this distance at the trajectory's end
  double hover_before_replan_s = 1.0;   // after NO_PATH or a failed call
  double plan_timeout_s = 60.0;         // deadline of Planner.Plan
  // Send the map as a delta against the last snapshot the planner answered
  // (the blocks changed since), the whole map when it answers that it lacks
  // that one (docs/api.md, "Map snapshots"); false: the whole map every time.
  bool snapshot_deltas = true;
  double predict_timeout_s = 30.0;      // deadline of SurfacePrediction.Predict
  double predict_period_s = 2.0;        // mission time between predictions
  // A new prediction "changes" when more than this share of its points lie
  // in 0.5 m cells the previous one left empty (or the other way round).
  double prediction_change_share = 0.1;
  int spm_input_points = 8192;          // N_C sent to the SPM
  // The compute-latency model: how much mission time a Predict or a Plan
  // call (with its snapshot encoding) takes while the drone flies on. By
  // default a fixed, stated latency per call, so the same mission gives the
  // same figures on any machine and load; with compute_time_scale > 0 the
  // measured wall time times that factor instead (realism studies: results
  // then depend on the machine and its load).
  double compute_time_scale = 0.0;
  double plan_latency_s = 0.13;     // p50 of Plan + encoding, fresh make mission (docs/benchmarks.md)
  double predict_latency_s = 0.02;  // p50 of Predict for one drone on this machine

  // The safety monitor (safety_monitor.h): at every depth frame the next
  // horizon_s of the trajectory against the map; when it is no longer safe
  // the drone brakes, holds and replans. horizon_s 0: off.
  SafetyCheckOptions safety;

  // Simulation.
  double sim_step_s = 0.05;
  double depth_period_s = 0.4;          // 2.5 Hz mapping (0.34 m apart at v_max)
  int depth_pixel_stride = 1;           // integrate every n-th pixel of the depth frame
  double map_resolution_m = 0.1;
  // The map reaches this far beyond the flight bounds (not below them), so a
  // trajectory that bends slightly out of the flight bounds is still in the map.
  double map_margin_m = 1.5;
  // Map with the capture camera's field of view (an RGB-D capture camera; the
  // depth camera's resolution and range are kept): the planner picks views by
  // what the capture camera sees, so the map must see the same.
  bool depth_fov_from_capture = true;
  // Start: on the ground in front of the building (the -y side), start_standoff_m
  // from its bounds, unless start_pose is given.
  std::optional<Pose4> start_pose;
  double start_standoff_m = 5.0;
  // Direction of the start from the building's centre, radians about +z
  // (-pi/2: the -y side). Benchmarks vary it between seeds.
  double start_azimuth_rad = -M_PI / 2;
  double takeoff_height_m = 0.0;        // 0: 40 % of the building's height, within [min height + 0.5, 6] m
  double initial_look_rad = 1.6;        // yaw sweep (total) after the climb

  CaptureOptions capture;
  eval::CoverageOptions coverage;

  // Outputs.
  bool record = true;                   // mission.prmission
  bool write_pictures = true;
  eval::PictureOptions pictures;
  int prediction_every = 1;             // write every n-th prediction as PLY (0: none)
  double trajectory_period_s = 0.1;     // rows of trajectory.csv
  double progress_period_s = 10.0;      // mission time between progress lines (0: none)
  double timeline_period_s = 5.0;       // rows of coverage_timeline.csv (mission time)
  bool log_cycles = false;              // one line per planning cycle (status, message, goal, compute)
  // Where progress and notices go; null: stdout.
  std::function<void(const std::string&)> log;

  absl::Status Validate() const;
};

// The config a mission flies with: options.config with the capture camera at
// the capture resolution (options.capture) and, with depth_fov_from_capture,
// the depth camera's field of view and pitch the capture camera's (square
// pixels at the depth camera's width). What every PlanRequest carries and the
// recording's header holds.
v1::MissionConfig MissionConfigAsFlown(const MissionOptions& options);

// `base` with `target` as its target bounds and flight bounds around them:
// the target grown by margin_xy_m horizontally and up to margin_z_m above its
// top, from the ground (base.ground_height_m).
v1::MissionConfig MissionConfigForTarget(const Bounds3d& target, v1::MissionConfig base, double margin_xy_m = 8.0,
                                         double margin_z_m = 4.0);

// The capture camera's intrinsics in a config as flown.
PinholeCamera CaptureCameraModel(const v1::MissionConfig& flown);

// The mission map's extent: the flight bounds grown by `margin_m`, not below.
Bounds3d MissionMapBounds(const v1::MissionConfig& config, double margin_m);

// Where a mission starts by default: on the ground (0.3 m up), along
// `azimuth_rad` from the target bounds' centre, `standoff_m` beyond where the
// ray leaves their footprint, facing the centre.
Pose4 MissionStartPose(const v1::MissionConfig& config, double azimuth_rad, double standoff_m);

struct MissionResult {
  bool completed = false;   // the planner said complete
  std::string stop_reason;  // why the mission ended
  std::string mode;         // "coverage", "exploration" or "coverage+exploration"
  double flight_time_s = 0.0;
  double path_length_m = 0.0;
  int64_t images = 0;
  int64_t planning_cycles = 0;
  int64_t failed_cycles = 0;  // cycles without a trajectory (no path, failed calls)
  int64_t planner_outages = 0;     // times the planner could not be reached (MissionOptions::planner_outage_s)
  double planner_outage_s = 0.0;   // wall time spent waiting for it, in all
  int64_t collisions = 0;
  int64_t safety_stops = 0;
  int64_t resumes = 0;        // times the mission was resumed after an interruption   // the safety monitor braked: the trajectory ahead was no longer safe
  double coverage = 0.0;      // share of ground-truth samples covered (coverage.h)
  double wall_time_s = 0.0;
  std::string out_dir;
  std::string report_path;
};

// Flies one mission with `platform` (client/vehicle.h: the simulator's,
// client/sim_platform.h, or a real vehicle's) and `services`. Errors:
// kInvalidArgument for bad options or an incomplete platform; kUnavailable
// when outputs cannot be written; a planner that rejects the requests
// (INVALID_ARGUMENT, UNIMPLEMENTED) ends the mission with that error after
// writing what was collected. Budgets and repeated planning failures end it
// normally (see MissionResult::stop_reason).
absl::StatusOr<MissionResult> FlyMission(const MissionPlatform& platform, const MissionOptions& options,
                                         MissionServices* services);

}  // namespace predrecon::client
