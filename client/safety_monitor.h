// The flight client's safety monitor (as FUEL's collision check): at every
// depth frame the client checks the part of the trajectory it is about to fly
// against the map as it is now. A trajectory was planned against the map of
// its time, with unknown space beyond the depth camera's range counted as
// free; when a wall or a roof appears where it goes, the drone must stop
// before it gets there, not after.
//
// FirstHazard walks the reference from `from_s` to `to_s` in steps of
// `step_s` and returns the first point closer than `clearance_m` to the
// centre of an occupied voxel of the map. StoppingPoint is where the drone comes to
// rest when it brakes at `a_max` from its velocity: the point to hold.
//
// Frames and units: world frame, metres, seconds.
// Thread-safety: pure functions over a borrowed, read-only map.
#pragma once

#include <functional>
#include <optional>

#include <Eigen/Core>

#include "core/voxel_map.h"

namespace predrecon::client {

struct SafetyCheckOptions {
  double horizon_s = 4.0;     // how far ahead of now the trajectory is checked
  double step_s = 0.05;       // sampling step along it
  // Closer than this to an occupied voxel's centre is unsafe: the body
  // (0.2 m) meets the voxel's face (0.05 m from its centre at 0.1 m) at 0.25 m.
  // The planner validates its trajectories at 0.3 m, so a fresh plan passes.
  double clearance_m = 0.28;
};

struct Hazard {
  double time_s = 0.0;                 // when the reference gets too close
  Eigen::Vector3d position_m;          // where
  Eigen::Vector3d obstacle_m;          // the occupied voxel's centre
};

std::optional<Hazard> FirstHazard(const VoxelMap& map, const std::function<Eigen::Vector3d(double)>& position_at,
                                  double from_s, double to_s, const SafetyCheckOptions& options);

// Where a drone at `position_m` moving at `velocity_mps` stops when it brakes
// at `a_max_mps2` along a straight line (v^2 / 2a ahead).
Eigen::Vector3d StoppingPoint(const Eigen::Vector3d& position_m, const Eigen::Vector3d& velocity_mps, double a_max_mps2);

}  // namespace predrecon::client
