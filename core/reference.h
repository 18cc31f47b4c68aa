// What a vehicle is asked to track: a reference position, yaw and velocity
// feed-forward as a function of time, and a reference through time-stamped
// poses. The simulator's UAV and a real vehicle's setpoint stream read the
// same form (sim/uav.h, client/vehicle.h).
//
// Frame: world W (z up, metres, yaw about +z, radians); time in seconds of
// mission time.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/geometry.h"

namespace predrecon {

struct ReferencePoint {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
};

using Reference = std::function<ReferencePoint(double time_s)>;

struct TimedPose {
  double time_s = 0.0;
  Pose4 pose;
};

// A reference through `poses` (times strictly increasing): linear in
// position with the segment's velocity as feed-forward, yaw along the
// shorter arc; before the first pose the first, after the last the last, at
// rest. Errors: kInvalidArgument for no poses, non-finite values or times
// that do not increase.
absl::StatusOr<Reference> MakeReference(std::vector<TimedPose> poses);

// Holds `pose` at rest, at any time.
Reference HoldReference(const Pose4& pose);

}  // namespace predrecon
