// A simple multirotor model for the simulator: a point mass with yaw that
// tracks a reference (time-stamped poses or a callable p(t), yaw(t)) under
// speed, acceleration and yaw-rate limits, and reports collisions of its
// body sphere with the scene instead of stopping silently.
//
// Frame: world W (z up, metres, yaw about +z, radians); time in seconds of
// simulated time, starting from the initial state's time_s.
#pragma once

#include <functional>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "core/reference.h"
#include "sim/renderer.h"

namespace predrecon::sim {

struct UavLimits {
  double v_max_mps = 0.85;           // speed limit (the paper's v_max)
  double a_max_mps2 = 1.0;           // acceleration limit
  double yaw_rate_max_radps = 0.5;   // yaw-rate limit (the paper's omega)
  double radius_m = 0.2;             // body sphere for collision checks
  double position_gain_per_s = 2.0;  // P gain of the position loop

  // OK, or kInvalidArgument naming the first non-positive or non-finite field.
  absl::Status Validate() const;
};

struct UavState {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;  // in (-pi, pi]
  double time_s = 0.0;

  Pose4 pose() const { return {position_m, yaw_rad}; }
};

// The reference types and MakeReference live in core/reference.h (a real
// vehicle tracks the same form); these names keep the simulator's callers.
using predrecon::MakeReference;
using predrecon::Reference;
using predrecon::ReferencePoint;
using predrecon::TimedPose;

struct Collision {
  double time_s = 0.0;                                       // end of the step that collided
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();      // drone position then
  Eigen::Vector3d surface_point_m = Eigen::Vector3d::Zero();  // the nearest hit found
  Eigen::Vector3d surface_normal = Eigen::Vector3d::Zero();
  uint16_t material_id = 0;
  bool is_ground = false;
};

class Uav {
 public:
  // `world` (borrowed, may be null: no collision checks) must outlive the
  // Uav. Errors: kInvalidArgument for invalid limits or a non-finite state.
  static absl::StatusOr<Uav> Create(const UavState& initial, const UavLimits& limits = {},
                                    const Renderer* world = nullptr);

  // Advances the simulated time by dt_s (in (0, 1] s) towards `reference`:
  // desired velocity = feed-forward + P correction, shortened so the drone
  // can brake within a_max, clamped to v_max; the velocity change is clamped
  // to a_max * dt and the yaw change to yaw_rate_max * dt. Then checks the
  // moved segment and the body sphere against the world (a collision is
  // recorded once when it starts; the drone flies on). Errors:
  // kInvalidArgument for a bad dt or a non-finite reference.
  absl::Status Step(double dt_s, const ReferencePoint& reference);

  // Steps with `dt_s` for `duration_s`, reading `reference` at the end time
  // of each step. Errors as Step.
  absl::Status Follow(const Reference& reference, double duration_s, double dt_s = 0.02);

  // Flies to `goal` until within tolerance_m (and yaw within 0.02 rad) and
  // nearly at rest. Errors: kDeadlineExceeded when not there after
  // max_time_s of simulated time; those of Step.
  absl::Status FlyTo(const Pose4& goal, double max_time_s, double dt_s = 0.02, double tolerance_m = 0.05);

  const UavState& state() const { return state_; }
  Pose4 pose() const { return state_.pose(); }
  double time_s() const { return state_.time_s; }
  const UavLimits& limits() const { return limits_; }

  // Every collision that started, oldest first.
  const std::vector<Collision>& collisions() const { return collisions_; }
  int collision_count() const { return static_cast<int>(collisions_.size()); }
  // True while the body sphere touches the scene (as of the last step).
  bool in_collision() const { return in_collision_; }

 private:
  Uav(const UavState& initial, const UavLimits& limits, const Renderer* world)
      : state_(initial), limits_(limits), world_(world) {}
  // The nearest hit of the swept body sphere from `from` to `to`, if any.
  std::optional<RayHit> CheckMotion(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;

  UavState state_;
  UavLimits limits_;
  const Renderer* world_;
  std::vector<Collision> collisions_;
  bool in_collision_ = false;
};

}  // namespace predrecon::sim
