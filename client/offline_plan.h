// Offline coverage plans for the simulator's scenes and for re-flights
// (predrecon-plan-offline; the algorithm is planner_service/offline_planner.h,
// docs/offline.md the method and figures). This file builds the planner's
// full-knowledge problem from a building mesh or from a first flight's
// outputs, and reads and writes plan files.
//
// Frames and units: world W (z up), metres, seconds, radians.
// Thread-safety: reentrant.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "planner_service/offline_planner.h"
#include "predrecon/v1/offline.pb.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon::client {

struct OfflineFlightOptions {
  // The occupancy map built from the surface (full knowledge).
  double map_resolution_m = 0.2;
  double map_margin_m = 1.5;  // beyond the flight bounds (not below), as the mission's map
  // Planning samples of the building's exterior surface, per square metre.
  double surface_density_per_m2 = 4.0;
  uint64_t seed = 7;
  // The start, as MissionOptions: on the ground, start_standoff_m beyond the
  // building's footprint along start_azimuth_rad.
  double start_azimuth_rad = -M_PI / 2;
  double start_standoff_m = 5.0;
  planner::OfflinePlannerOptions planner;
  // Wall-clock budget of the planning, seconds (0: none): past it the plan
  // fails with DEADLINE_EXCEEDED (never a worse plan, so plans stay repeatable).
  double time_budget_s = 0.0;

  // kInvalidArgument naming the first field out of range.
  absl::Status Validate() const;
};

// The plan for a building known in full: `occupied_m`, points on all of its
// surface dense enough that their voxels leave no gaps (the obstacles), and
// `surface`, the exterior surface to cover, with normals (as a mission's
// coverage measures it); `name` says where they come from. `config` as the
// mission will fly it; its capture camera's field of view and pitch are used.
// For a simulator scene: PlanOfflineForScene (client/sim_platform.h).
absl::StatusOr<v1::CoveragePlan> PlanOfflineForSurface(const std::vector<Eigen::Vector3f>& occupied_m,
                                                       PointCloud3f surface, const std::string& name,
                                                       const v1::MissionConfig& config,
                                                       const OfflineFlightOptions& options);

// The re-flight after a first mission written to `mission_dir` (map.ply and
// manifest.csv of predrecon-fly): the map's surface that the first flight's
// images did not cover (fewer than two views the triangulation angle apart:
// missed, or seen only once), planned from the same start. The plan's stats
// carry the map's covered share before and expected after.
absl::StatusOr<v1::CoveragePlan> PlanReflight(const std::string& mission_dir, const v1::MissionConfig& config,
                                              const OfflineFlightOptions& options);

// *.textproto / *.txtpb: text format; anything else: binary. Errors name the file.
absl::Status WriteCoveragePlan(const v1::CoveragePlan& plan, const std::string& path);
absl::StatusOr<v1::CoveragePlan> ReadCoveragePlan(const std::string& path);

}  // namespace predrecon::client
