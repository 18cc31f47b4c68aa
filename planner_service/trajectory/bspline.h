// Uniform B-splines for the planner's trajectories (the paper's trajectory
// stage, Section V-C, after Zhou et al. 2019, "Robust and efficient quadrotor
// trajectory generation for fast autonomous flight"): a degree-p spline of
// position in R^3 and a separate 1-D spline of yaw with the same knot span and
// number of segments, plus their conversion from a local path (a few 4-DoF
// waypoints) and their sampled form (the sampled fields of v1::Trajectory).
//
// Convention: n control points Q_0..Q_{n-1}, degree p, knot span dt; knots at
// (k - p) * dt, so the spline is defined on [0, (n - p) * dt], segment s
// (0 <= s < n - p) covers [s * dt, (s + 1) * dt) and uses Q_s..Q_{s+p}. The
// derivative of such a spline is again one of them, of degree p - 1, with
// control points (Q_{i+1} - Q_i) / dt, on the same interval.
//
// Frames and units: world frame W (core/geometry.h), metres, seconds,
// radians; yaw about +z, unwrapped (continuous, not normalised) in the
// splines. Thread-safety: const methods and free functions are reentrant.
#pragma once

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"

namespace predrecon::planner {

// The largest spline degree supported.
inline constexpr int kMaxBSplineDegree = 7;

// Weights of the p + 1 control points Q_s..Q_{s+p} of segment s for the
// `order`-th time derivative at local parameter u in [0, 1] (t = (s + u) dt):
// d^order C / dt^order (t) = sum_j weights[j] Q_{s+j}. Zero for order > p.
// `weights` must hold degree + 1 values. Preconditions: 0 <= degree <=
// kMaxBSplineDegree, order >= 0, knot_span_s > 0.
void UniformBasisWeights(int degree, double u, int order, double knot_span_s, double* weights);

// A uniform B-spline of any dimension (control points are the columns).
class UniformBSpline {
 public:
  UniformBSpline() = default;
  // INVALID_ARGUMENT unless 0 <= degree <= kMaxBSplineDegree, there are at
  // least degree + 1 control points, every value is finite and knot_span_s > 0.
  static absl::StatusOr<UniformBSpline> Create(Eigen::MatrixXd control_points, int degree, double knot_span_s);

  int degree() const { return degree_; }
  int dimension() const { return static_cast<int>(control_points_.rows()); }
  int num_control_points() const { return static_cast<int>(control_points_.cols()); }
  int num_segments() const { return num_control_points() - degree_; }
  double knot_span_s() const { return knot_span_s_; }
  double duration_s() const { return num_segments() * knot_span_s_; }
  bool empty() const { return control_points_.cols() == 0; }
  const Eigen::MatrixXd& control_points() const { return control_points_; }
  Eigen::MatrixXd& mutable_control_points() { return control_points_; }
  // Changes the time scale only (the geometry stays): derivatives of order k
  // scale by (old / new)^k. Precondition: knot_span_s > 0.
  void set_knot_span_s(double knot_span_s) { knot_span_s_ = knot_span_s; }

  // The `order`-th time derivative at t_s, clamped to [0, duration_s()].
  // Empty spline: an empty vector.
  Eigen::VectorXd Evaluate(double t_s, int order = 0) const;
  // The derivative spline (degree p - 1, n - 1 control points, same interval).
  // For degree 0: the zero spline of degree 0 with as many segments.
  UniformBSpline Derivative() const;

 private:
  UniformBSpline(Eigen::MatrixXd control_points, int degree, double knot_span_s)
      : control_points_(std::move(control_points)), degree_(degree), knot_span_s_(knot_span_s) {}

  Eigen::MatrixXd control_points_;
  int degree_ = 3;
  double knot_span_s_ = 1.0;
};

// Least-squares fit of a uniform B-spline through `samples` (one column per
// knot, N + 1 columns for N segments: sample j is the value at t = j dt), so
// that n = N + degree control points result. `start_derivatives` and
// `end_derivatives` hold the 1st, 2nd, ... derivatives at t = 0 and at the end
// (one column each, at most degree - 1 columns; fewer leave the higher ones
// free). The end samples and the given derivatives are met to about 1e-6 of
// their scale (they are weighted 1000 times the interior samples); a tiny jerk
// regulariser keeps the system definite. INVALID_ARGUMENT for fewer than 2
// samples, mismatched rows, too many derivative columns, a bad degree or
// knot span, or non-finite input.
absl::StatusOr<UniformBSpline> FitUniformBSpline(const Eigen::MatrixXd& samples, int degree, double knot_span_s,
                                                 const Eigen::MatrixXd& start_derivatives,
                                                 const Eigen::MatrixXd& end_derivatives);

// The control points Q_0..Q_{p-1} (columns) that give a degree-p spline of
// knot span dt the value and derivatives `state` at t = 0 (column k: the k-th
// derivative, k = 0..p-1; missing columns count as zero). With `at_end`, the
// last p control points Q_{n-p}..Q_{n-1} that give that state at the end.
// Preconditions: 1 <= degree <= kMaxBSplineDegree, knot_span_s > 0, state has
// at least one column.
Eigen::MatrixXd BoundaryControlPoints(const Eigen::MatrixXd& state, int degree, double knot_span_s, bool at_end);

// Each angle moved by a multiple of 2 pi so that it lies within pi of the
// previous one (the first is kept): a continuous yaw sequence.
std::vector<double> UnwrapAngles(const std::vector<double>& angles_rad);

// Position and yaw splines over the same interval (same knot span and number
// of segments; the degrees may differ). Time t is relative to the start.
struct SplineTrajectory {
  UniformBSpline position;  // dimension 3, metres
  UniformBSpline yaw;       // dimension 1, radians, unwrapped

  // OK when both splines are set, of dimensions 3 and 1, with the same knot
  // span and number of segments; else INVALID_ARGUMENT.
  absl::Status Validate() const;

  double duration_s() const { return position.duration_s(); }
  double knot_span_s() const { return position.knot_span_s(); }
  // Changes the time scale of both splines (see UniformBSpline::set_knot_span_s).
  void set_knot_span_s(double knot_span_s) {
    position.set_knot_span_s(knot_span_s);
    yaw.set_knot_span_s(knot_span_s);
  }

  // At t_s clamped to [0, duration_s()]: m, m/s, m/s^2, m/s^3, rad, rad/s.
  Eigen::Vector3d Position(double t_s) const { return position.Evaluate(t_s, 0); }
  Eigen::Vector3d Velocity(double t_s) const { return position.Evaluate(t_s, 1); }
  Eigen::Vector3d Acceleration(double t_s) const { return position.Evaluate(t_s, 2); }
  Eigen::Vector3d Jerk(double t_s) const { return position.Evaluate(t_s, 3); }
  double Yaw(double t_s) const { return yaw.Evaluate(t_s, 0)[0]; }  // unwrapped
  double YawRate(double t_s) const { return yaw.Evaluate(t_s, 1)[0]; }
  // Position and yaw normalised to (-pi, pi].
  Pose4 PoseAt(double t_s) const;
};

// The sampled form of a trajectory (v1::Trajectory's sample_* fields).
struct SampledTrajectory {
  double period_s = 0.1;
  // Sample k is at t = k * period_s, k = 0..ceil(duration / period_s); the
  // last one is clamped to the end (the trajectory ends at rest there).
  std::vector<Eigen::Vector3d> positions_m;
  std::vector<Eigen::Vector3d> velocities_mps;
  std::vector<double> yaws_rad;  // normalised to (-pi, pi]
};

// Samples `trajectory` every `period_s` (> 0; else an empty result).
SampledTrajectory SampleTrajectory(const SplineTrajectory& trajectory, double period_s);

// Dynamic limits of the drone (the paper's flights: 0.85 m/s, 1 m/s^2, 0.5 rad/s).
struct DynamicLimits {
  double max_velocity_mps = 0.85;      // speed, norm of the velocity
  double max_acceleration_mps2 = 1.0;  // norm of the acceleration
  double max_yaw_rate_radps = 0.5;
  // INVALID_ARGUMENT naming the first field that is not finite and > 0.
  absl::Status Validate() const;
};

// The drone's state where the trajectory starts (its position and yaw are the
// first waypoint's).
struct StartState {
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_mps2 = Eigen::Vector3d::Zero();
  double yaw_rate_radps = 0.0;
};

struct WaypointSplineOptions {
  int degree = 3;      // position spline degree, in [3, kMaxBSplineDegree]
  int yaw_degree = 3;  // yaw spline degree, in [1, kMaxBSplineDegree]
  // Largest distance between consecutive knot samples, metres: the knot span
  // is about control_spacing_m / max_velocity (0.35 m as in the paper's code).
  double control_spacing_m = 0.35;
  // Speed at a corner of the path: the velocity change there may take about
  // corner_spans knot spans at the acceleration limit; > 0.
  double corner_spans = 1.0;
  // Step of the time-parameterisation grid, seconds of cruise; > 0.
  double profile_step_s = 0.02;
  // At most this many segments (longer paths: INVALID_ARGUMENT).
  int max_segments = 4000;
  absl::Status Validate() const;
};

// The initial trajectory of a local path, and when it passes its waypoints.
struct WaypointSpline {
  SplineTrajectory trajectory;
  std::vector<double> waypoint_times_s;   // one per waypoint; first 0, last duration
  std::vector<double> waypoint_yaws_rad;  // the waypoint yaws, unwrapped along the path
};

// Conversion from waypoints: the polyline through `waypoints` (start first,
// goal last) is time-parameterised with a velocity profile that starts at the
// start speed (along the first leg), respects max_velocity and
// max_acceleration along the path and max_yaw_rate per leg (yaw linear in
// time along each leg, unwrapped), slows down at corners and stops at the
// goal; it is sampled at knots of span ~control_spacing_m / max_velocity
// (uniform, so that the total duration is a whole number of spans; the profile
// is delayed by (degree - 2) / 2 spans at an end at rest, where the spline
// needs that long to build up its acceleration), and a
// B-spline is fitted through the samples (FitUniformBSpline) with the start
// state's velocity and acceleration (and yaw rate) and a rest state at the
// goal. At least degree + 1 segments. INVALID_ARGUMENT for fewer than 2
// waypoints, non-finite values, bad limits or options, or a path that needs
// more than max_segments segments.
absl::StatusOr<WaypointSpline> SplineFromWaypoints(const std::vector<Pose4>& waypoints, const StartState& start,
                                                   const DynamicLimits& limits,
                                                   const WaypointSplineOptions& options = {});

}  // namespace predrecon::planner
