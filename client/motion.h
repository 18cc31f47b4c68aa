// The mission's motion primitives that are not planned: the take-off with
// its initial look at the building, and the predefined orbit of the
// explore-then-exploit baseline. Each is a reference through timed poses
// (core/reference.h) within the vehicle's limits.
//
// Frames and units: world W (z up, metres, yaw about +z), mission time in s.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "client/vehicle.h"
#include "core/geometry.h"
#include "core/reference.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon::client {

// A predefined orbit around the target: a loop at standoff_m from its
// footprint (straight along the sides, quarter circles round the corners),
// at height_share of the building's height, facing the building, at
// speed_share of the velocity limit. It starts at the loop's point nearest
// the drone after the take-off and goes once round, anticlockwise.
struct OrbitOptions {
  double standoff_m = 6.0;
  double height_share = 0.6;
  double speed_share = 0.8;
};

struct TakeOffSequence {
  std::vector<TimedPose> poses;
  double height_m = 0.0;
};

// The take-off from `start` at time t0_s: straight up to `takeoff_height_m`
// (0: 40 % of the building's height, within [min height + 0.5, 6] m above
// the ground, and 1 m under the flight bounds' top) at 60 % of the velocity
// limit, then the initial look: a yaw sweep of `initial_look_rad` in all (to
// one side, to the other, back) in steps of at most 1 rad at 80 % of the
// yaw-rate limit.
TakeOffSequence TakeOffPoses(const v1::MissionConfig& config, const VehicleLimits& limits, const Pose4& start,
                             double t0_s, double takeoff_height_m, double initial_look_rad);

// The predefined orbit (OrbitOptions) after `poses` (not empty): a straight
// climb or descent to the loop's nearest point, then once round, inside the
// flight bounds and 1 m clear of their sides. Returns where it ends;
// `description` says what it is, for the log.
Eigen::Vector3d AppendOrbit(const v1::MissionConfig& config, const OrbitOptions& orbit, const VehicleLimits& limits,
                            std::vector<TimedPose>* poses, std::string* description);

}  // namespace predrecon::client
