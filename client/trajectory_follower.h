// The reference a simulated (or real) drone follows from a planned
// v1::Trajectory: position, yaw and feed-forward velocity at mission time t.
// Uses the trajectory's sampled form when present (linear interpolation
// between samples, yaw along the shorter way), else evaluates the uniform
// B-splines (knots at (k - p) dt, the convention of
// planner_service/trajectory/bspline.h). Before the start the reference is the
// first point, after the end the last one at rest.
//
// Frames and units: world frame, metres, seconds, radians.
// Thread-safety: const methods are reentrant.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "predrecon/v1/geometry.pb.h"
#include "core/reference.h"

namespace predrecon::client {

class TrajectoryReference {
 public:
  // INVALID_ARGUMENT when the trajectory has neither samples nor a valid
  // spline (too few control points, bad degree or knot span, non-finite
  // values, inconsistent sample counts).
  static absl::StatusOr<TrajectoryReference> Create(const v1::Trajectory& trajectory);

  // A reference that holds `position_m` and `yaw_rad` (hovering).
  static TrajectoryReference Hold(const Eigen::Vector3d& position_m, double yaw_rad);

  ReferencePoint At(double time_s) const;
  double start_time_s() const { return start_s_; }
  double end_time_s() const { return start_s_ + duration_s_; }
  // Where the trajectory ends (the local goal).
  Eigen::Vector3d final_position_m() const { return At(end_time_s()).position_m; }
  double final_yaw_rad() const { return At(end_time_s()).yaw_rad; }
  bool is_hold() const { return hold_; }
  // Length of the path, metres (from the samples or 0.05 s steps of the spline).
  double length_m() const;

 private:
  TrajectoryReference() = default;
  Eigen::Vector3d SplinePosition(double tau, int order) const;
  double SplineYaw(double tau) const;

  double start_s_ = 0.0;
  double duration_s_ = 0.0;
  bool hold_ = false;
  // Sampled form.
  double period_s_ = 0.0;
  std::vector<Eigen::Vector3d> positions_m_, velocities_mps_;
  std::vector<double> yaws_rad_;
  // Spline form.
  int degree_ = 0, yaw_degree_ = 0;
  double knot_span_s_ = 0.0;
  std::vector<Eigen::Vector3d> control_points_m_;
  std::vector<double> yaw_control_points_rad_;
};

// Value of the uniform B-spline with control points `cp` (scalar or vector
// values through T), degree p and knot span dt at time tau (clamped to
// [0, (n - p) dt]), or its first derivative when `order` is 1. Exposed for tests.
Eigen::Vector3d EvaluateUniformBSpline(const std::vector<Eigen::Vector3d>& cp, int degree, double knot_span_s,
                                       double tau_s, int order = 0);

}  // namespace predrecon::client
