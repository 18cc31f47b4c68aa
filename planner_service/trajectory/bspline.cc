#include "planner_service/trajectory/bspline.h"

#include <Eigen/LU>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace predrecon::planner {
namespace {

bool Finite(double v) { return std::isfinite(v); }

bool PositiveFinite(double v) { return std::isfinite(v) && v > 0; }

}  // namespace

void UniformBasisWeights(int degree, double u, int order, double knot_span_s, double* weights) {
  const int p = degree;
  for (int j = 0; j <= p; ++j) weights[j] = 0.0;
  if (order > p || order < 0) return;
  // Basis functions of degree q = p - order on integer knots (Cox-de Boor,
  // as in Piegl and Tiller's BasisFuns): left[j] = u + j - 1,
  // right[j] = j - u, and every denominator right[r+1] + left[j-r] equals j.
  const int q = p - order;
  double n[kMaxBSplineDegree + 2];
  n[0] = 1.0;
  for (int j = 1; j <= q; ++j) {
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      const double right = (r + 1) - u;
      const double left = u + (j - r) - 1;
      const double temp = n[r] / j;
      n[r] = saved + right * temp;
      saved = left * temp;
    }
    n[j] = saved;
  }
  // Each derivative: the derivative control points are (Q_{i+1} - Q_i) / dt,
  // so a weight c_i on them is a weight (c_{i-1} - c_i) / dt on Q_i.
  int len = q + 1;
  const double inv_dt = 1.0 / knot_span_s;
  for (int k = 0; k < order; ++k) {
    double next[kMaxBSplineDegree + 2];
    for (int j = 0; j <= len; ++j) {
      next[j] = ((j > 0 ? n[j - 1] : 0.0) - (j < len ? n[j] : 0.0)) * inv_dt;
    }
    ++len;
    for (int j = 0; j < len; ++j) n[j] = next[j];
  }
  for (int j = 0; j <= p; ++j) weights[j] = n[j];
}

absl::StatusOr<UniformBSpline> UniformBSpline::Create(Eigen::MatrixXd control_points, int degree, double knot_span_s) {
  if (degree < 0 || degree > kMaxBSplineDegree) {
    return absl::InvalidArgumentError(absl::StrCat("degree: must be in [0, ", kMaxBSplineDegree, "]"));
  }
  if (control_points.cols() < degree + 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("control_points: need at least degree + 1 = ", degree + 1, ", got ", control_points.cols()));
  }
  if (control_points.rows() < 1) return absl::InvalidArgumentError("control_points: dimension must be >= 1");
  if (!control_points.allFinite()) return absl::InvalidArgumentError("control_points: must be finite");
  if (!PositiveFinite(knot_span_s)) return absl::InvalidArgumentError("knot_span_s: must be finite and > 0");
  return UniformBSpline(std::move(control_points), degree, knot_span_s);
}

Eigen::VectorXd UniformBSpline::Evaluate(double t_s, int order) const {
  if (empty()) return Eigen::VectorXd();
  const int segments = num_segments();
  const double x = std::clamp(t_s / knot_span_s_, 0.0, static_cast<double>(segments));
  const int s = std::min(static_cast<int>(std::floor(x)), segments - 1);
  const double u = x - s;
  double w[kMaxBSplineDegree + 1];
  UniformBasisWeights(degree_, u, order, knot_span_s_, w);
  Eigen::VectorXd value = Eigen::VectorXd::Zero(dimension());
  for (int j = 0; j <= degree_; ++j) value += w[j] * control_points_.col(s + j);
  return value;
}

UniformBSpline UniformBSpline::Derivative() const {
  if (empty()) return UniformBSpline();
  if (degree_ == 0) {
    return UniformBSpline(Eigen::MatrixXd::Zero(dimension(), num_control_points()), 0, knot_span_s_);
  }
  const int n = num_control_points();
  Eigen::MatrixXd d = (control_points_.rightCols(n - 1) - control_points_.leftCols(n - 1)) / knot_span_s_;
  return UniformBSpline(std::move(d), degree_ - 1, knot_span_s_);
}

absl::StatusOr<UniformBSpline> FitUniformBSpline(const Eigen::MatrixXd& samples, int degree, double knot_span_s,
                                                 const Eigen::MatrixXd& start_derivatives,
                                                 const Eigen::MatrixXd& end_derivatives) {
  if (degree < 1 || degree > kMaxBSplineDegree) {
    return absl::InvalidArgumentError(absl::StrCat("degree: must be in [1, ", kMaxBSplineDegree, "]"));
  }
  if (!PositiveFinite(knot_span_s)) return absl::InvalidArgumentError("knot_span_s: must be finite and > 0");
  if (samples.cols() < 2) return absl::InvalidArgumentError("samples: need at least 2");
  const int d = static_cast<int>(samples.rows());
  if (d < 1) return absl::InvalidArgumentError("samples: dimension must be >= 1");
  for (const Eigen::MatrixXd* m : {&start_derivatives, &end_derivatives}) {
    if (m->cols() > 0 && m->rows() != d) {
      return absl::InvalidArgumentError("derivatives: must have as many rows as the samples");
    }
    if (m->cols() > degree - 1) {
      return absl::InvalidArgumentError(absl::StrCat("derivatives: at most degree - 1 = ", degree - 1, " columns"));
    }
    if (!m->allFinite()) return absl::InvalidArgumentError("derivatives: must be finite");
  }
  if (!samples.allFinite()) return absl::InvalidArgumentError("samples: must be finite");

  const int segments = static_cast<int>(samples.cols()) - 1;
  const int n = segments + degree;
  constexpr double kBoundaryWeight = 1000.0;
  constexpr double kRegulariserWeight = 1e-3;
  std::vector<Eigen::Triplet<double>> triplets;
  std::vector<Eigen::VectorXd> rhs;
  double w[kMaxBSplineDegree + 1];
  int row = 0;
  auto add_row = [&](int segment, double u, int order, double weight, const Eigen::VectorXd& value) {
    UniformBasisWeights(degree, u, order, knot_span_s, w);
    const double scale = weight * std::pow(knot_span_s, order);  // same units for every order
    for (int j = 0; j <= degree; ++j) {
      if (w[j] != 0.0) triplets.emplace_back(row, segment + j, scale * w[j]);
    }
    rhs.push_back(scale * value);
    ++row;
  };
  for (int j = 0; j <= segments; ++j) {
    const int s = std::min(j, segments - 1);
    const bool end = j == 0 || j == segments;
    add_row(s, j - s, 0, end ? kBoundaryWeight : 1.0, samples.col(j));
  }
  for (int k = 0; k < start_derivatives.cols(); ++k) {
    add_row(0, 0.0, k + 1, kBoundaryWeight, start_derivatives.col(k));
  }
  for (int k = 0; k < end_derivatives.cols(); ++k) {
    add_row(segments - 1, 1.0, k + 1, kBoundaryWeight, end_derivatives.col(k));
  }
  // Regulariser: third (or lower) differences of the control points.
  const int diff_order = std::min(3, n - 1);
  static constexpr double kDiff[4][4] = {{1, 0, 0, 0}, {-1, 1, 0, 0}, {1, -2, 1, 0}, {-1, 3, -3, 1}};
  for (int i = 0; i + diff_order < n; ++i) {
    for (int j = 0; j <= diff_order; ++j) triplets.emplace_back(row, i + j, kRegulariserWeight * kDiff[diff_order][j]);
    rhs.push_back(Eigen::VectorXd::Zero(d));
    ++row;
  }
  Eigen::SparseMatrix<double> a(row, n);
  a.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::MatrixXd b(row, d);
  for (int r = 0; r < row; ++r) b.row(r) = rhs[r].transpose();
  const Eigen::SparseMatrix<double> normal = Eigen::SparseMatrix<double>(a.transpose() * a);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(normal);
  if (solver.info() != Eigen::Success) return absl::InternalError("B-spline fit: normal equations not definite");
  const Eigen::MatrixXd atb = a.transpose() * b;
  const Eigen::MatrixXd q = solver.solve(atb);
  if (solver.info() != Eigen::Success || !q.allFinite()) return absl::InternalError("B-spline fit: solve failed");
  return UniformBSpline::Create(q.transpose(), degree, knot_span_s);
}

Eigen::MatrixXd BoundaryControlPoints(const Eigen::MatrixXd& state, int degree, double knot_span_s, bool at_end) {
  const int p = degree;
  const int d = static_cast<int>(state.rows());
  Eigen::MatrixXd m(p, p);
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(p, d);
  double w[kMaxBSplineDegree + 1];
  for (int k = 0; k < p; ++k) {
    UniformBasisWeights(p, at_end ? 1.0 : 0.0, k, knot_span_s, w);
    // At u = 0 the last weight is zero, at u = 1 the first one.
    for (int j = 0; j < p; ++j) m(k, j) = w[at_end ? j + 1 : j];
    if (k < state.cols()) s.row(k) = state.col(k).transpose();
  }
  return m.partialPivLu().solve(s).transpose();
}

std::vector<double> UnwrapAngles(const std::vector<double>& angles_rad) {
  std::vector<double> out(angles_rad.size());
  for (std::size_t i = 0; i < angles_rad.size(); ++i) {
    out[i] = i == 0 ? angles_rad[0] : out[i - 1] + NormalizeAngle(angles_rad[i] - out[i - 1]);
  }
  return out;
}

absl::Status SplineTrajectory::Validate() const {
  if (position.empty() || yaw.empty()) return absl::InvalidArgumentError("trajectory: empty spline");
  if (position.dimension() != 3) return absl::InvalidArgumentError("position: dimension must be 3");
  if (yaw.dimension() != 1) return absl::InvalidArgumentError("yaw: dimension must be 1");
  if (position.num_segments() != yaw.num_segments()) {
    return absl::InvalidArgumentError("yaw: must have as many segments as position");
  }
  if (std::abs(position.knot_span_s() - yaw.knot_span_s()) > 1e-12 * position.knot_span_s()) {
    return absl::InvalidArgumentError("yaw: must have the knot span of position");
  }
  return absl::OkStatus();
}

Pose4 SplineTrajectory::PoseAt(double t_s) const {
  Pose4 pose;
  pose.position_m = Position(t_s);
  pose.yaw_rad = NormalizeAngle(Yaw(t_s));
  return pose;
}

SampledTrajectory SampleTrajectory(const SplineTrajectory& trajectory, double period_s) {
  SampledTrajectory out;
  out.period_s = period_s;
  if (!PositiveFinite(period_s) || trajectory.position.empty() || trajectory.yaw.empty()) return out;
  const double duration = trajectory.duration_s();
  // At most a million samples (a guard against a runaway duration).
  if (!std::isfinite(duration) || duration / period_s > 1e6) return out;
  const int count = static_cast<int>(std::ceil(duration / period_s - 1e-9)) + 1;
  out.positions_m.reserve(count);
  out.velocities_mps.reserve(count);
  out.yaws_rad.reserve(count);
  for (int k = 0; k < count; ++k) {
    const double t = std::min(k * period_s, duration);
    out.positions_m.push_back(trajectory.Position(t));
    out.velocities_mps.push_back(trajectory.Velocity(t));
    out.yaws_rad.push_back(NormalizeAngle(trajectory.Yaw(t)));
  }
  return out;
}

absl::Status DynamicLimits::Validate() const {
  if (!PositiveFinite(max_velocity_mps)) return absl::InvalidArgumentError("max_velocity_mps: must be finite and > 0");
  if (!PositiveFinite(max_acceleration_mps2)) {
    return absl::InvalidArgumentError("max_acceleration_mps2: must be finite and > 0");
  }
  if (!PositiveFinite(max_yaw_rate_radps)) {
    return absl::InvalidArgumentError("max_yaw_rate_radps: must be finite and > 0");
  }
  return absl::OkStatus();
}

absl::Status WaypointSplineOptions::Validate() const {
  if (degree < 3 || degree > kMaxBSplineDegree) {
    return absl::InvalidArgumentError(absl::StrCat("degree: must be in [3, ", kMaxBSplineDegree, "]"));
  }
  if (yaw_degree < 1 || yaw_degree > kMaxBSplineDegree) {
    return absl::InvalidArgumentError(absl::StrCat("yaw_degree: must be in [1, ", kMaxBSplineDegree, "]"));
  }
  if (!PositiveFinite(control_spacing_m)) {
    return absl::InvalidArgumentError("control_spacing_m: must be finite and > 0");
  }
  if (!PositiveFinite(corner_spans)) return absl::InvalidArgumentError("corner_spans: must be finite and > 0");
  if (!PositiveFinite(profile_step_s)) return absl::InvalidArgumentError("profile_step_s: must be finite and > 0");
  if (max_segments < 1) return absl::InvalidArgumentError("max_segments: must be >= 1");
  return absl::OkStatus();
}

absl::StatusOr<WaypointSpline> SplineFromWaypoints(const std::vector<Pose4>& waypoints, const StartState& start,
                                                   const DynamicLimits& limits, const WaypointSplineOptions& options) {
  RETURN_IF_ERROR(limits.Validate());
  RETURN_IF_ERROR(options.Validate());
  const int num_wp = static_cast<int>(waypoints.size());
  if (num_wp < 2) return absl::InvalidArgumentError("waypoints: need at least 2 (start and goal)");
  for (int k = 0; k < num_wp; ++k) {
    if (!waypoints[k].position_m.allFinite() || !Finite(waypoints[k].yaw_rad)) {
      return absl::InvalidArgumentError(absl::StrCat("waypoints[", k, "]: must be finite"));
    }
  }
  if (!start.velocity_mps.allFinite() || !start.acceleration_mps2.allFinite() || !Finite(start.yaw_rate_radps)) {
    return absl::InvalidArgumentError("start: velocity, acceleration and yaw rate must be finite");
  }
  const double v_max = limits.max_velocity_mps;
  const double a_max = limits.max_acceleration_mps2;
  const double w_max = limits.max_yaw_rate_radps;
  const int p = options.degree;
  const int min_segments = std::max(p, options.yaw_degree) + 1;
  const double dt0 = options.control_spacing_m / v_max;

  std::vector<double> raw_yaws(num_wp);
  for (int k = 0; k < num_wp; ++k) raw_yaws[k] = waypoints[k].yaw_rad;
  const std::vector<double> yaws = UnwrapAngles(raw_yaws);

  // Legs: cruise time T (at the velocity or the yaw-rate limit, whichever is
  // slower), cruise velocity vector, and the bound on r dr/dtau (r = dtau/dt,
  // the rate of progress in cruise time) that keeps |a| <= a_max.
  const int num_legs = num_wp - 1;
  std::vector<double> leg_time(num_legs), leg_alpha(num_legs);
  std::vector<Eigen::Vector3d> leg_velocity(num_legs);
  const double alpha_cap = 4.0 * a_max / v_max;
  for (int k = 0; k < num_legs; ++k) {
    const Eigen::Vector3d delta = waypoints[k + 1].position_m - waypoints[k].position_m;
    const double length = delta.norm();
    const double t = std::max(length / v_max, std::abs(yaws[k + 1] - yaws[k]) / w_max);
    leg_time[k] = t > 1e-9 ? t : 0.0;
    leg_velocity[k] = leg_time[k] > 0 ? Eigen::Vector3d(delta / leg_time[k]) : Eigen::Vector3d::Zero();
    leg_alpha[k] = length > 1e-9 ? std::min(a_max * leg_time[k] / length, alpha_cap) : alpha_cap;
  }

  WaypointSpline out;
  out.waypoint_yaws_rad = yaws;
  out.waypoint_times_s.assign(num_wp, 0.0);

  // The time-parameterisation grid over cruise time tau.
  std::vector<double> tau{0.0}, cap{1.0}, step_alpha;
  std::vector<Eigen::Vector3d> node_pos{waypoints[0].position_m};
  std::vector<double> node_yaw{yaws[0]};
  std::vector<int> wp_node(num_wp, 0);
  double tau_total = 0;
  for (double t : leg_time) tau_total += t;
  const double h = std::max(options.profile_step_s, tau_total / 20000.0);
  for (int k = 0; k < num_legs; ++k) {
    wp_node[k] = static_cast<int>(tau.size()) - 1;
    if (leg_time[k] <= 0) continue;
    const int m = std::max(1, static_cast<int>(std::ceil(leg_time[k] / h)));
    const double tau0 = tau.back();
    for (int i = 1; i <= m; ++i) {
      const double f = static_cast<double>(i) / m;
      tau.push_back(tau0 + f * leg_time[k]);
      cap.push_back(1.0);
      step_alpha.push_back(leg_alpha[k]);
      node_pos.push_back(waypoints[k].position_m + f * (waypoints[k + 1].position_m - waypoints[k].position_m));
      node_yaw.push_back(yaws[k] + f * (yaws[k + 1] - yaws[k]));
    }
  }
  wp_node[num_wp - 1] = static_cast<int>(tau.size()) - 1;
  const int nodes = static_cast<int>(tau.size());

  double duration = 0.0;
  int segments = min_segments;
  Eigen::MatrixXd pos_samples, yaw_samples;
  if (nodes < 2) {
    // Nothing to fly and nothing to turn: hover at the start.
    duration = min_segments * dt0;
    pos_samples = waypoints[0].position_m.replicate(1, segments + 1);
    yaw_samples = Eigen::MatrixXd::Constant(1, segments + 1, yaws[0]);
    out.waypoint_times_s.back() = duration;
  } else {
    // Corner speeds: the velocity change between two legs at rate r takes
    // about corner_spans knot spans at a_max.
    const double corner_window = options.corner_spans * dt0;
    int prev_leg = -1;
    for (int k = 0; k < num_legs; ++k) {
      if (leg_time[k] <= 0) continue;
      if (prev_leg >= 0) {
        const double dv = (leg_velocity[k] - leg_velocity[prev_leg]).norm();
        if (dv > 1e-9) {
          double& c = cap[wp_node[k]];
          c = std::min(c, a_max * corner_window / dv);
        }
      }
      prev_leg = k;
    }
    int first_leg = 0;
    while (leg_time[first_leg] <= 0) ++first_leg;
    const double first_speed = leg_velocity[first_leg].norm();
    double r0 = 0.0;
    if (first_speed > 1e-9) {
      r0 = std::clamp(start.velocity_mps.dot(leg_velocity[first_leg]) / (first_speed * first_speed), 0.0, 1.0);
    }
    cap[0] = r0;
    cap[nodes - 1] = 0.0;
    // Forward and backward passes on r^2 (r dr/dtau <= alpha per step).
    std::vector<double> r(nodes);
    r[0] = r0;
    for (int i = 0; i + 1 < nodes; ++i) {
      r[i + 1] = std::min(cap[i + 1], std::sqrt(r[i] * r[i] + 2 * step_alpha[i] * (tau[i + 1] - tau[i])));
    }
    for (int i = nodes - 2; i >= 0; --i) {
      r[i] = std::min(r[i], std::sqrt(r[i + 1] * r[i + 1] + 2 * step_alpha[i] * (tau[i + 1] - tau[i])));
    }
    std::vector<double> time(nodes, 0.0);
    for (int i = 0; i + 1 < nodes; ++i) {
      const double dtau = tau[i + 1] - tau[i];
      const double sum = r[i] + r[i + 1];
      time[i + 1] = time[i] + (sum > 1e-9 ? 2 * dtau / sum : 2 * std::sqrt(dtau / step_alpha[i]));
    }
    const double profile_time = time.back();
    // A spline that starts (or ends) at rest with zero acceleration cannot
    // follow the profile's step in acceleration there: it needs a knot span
    // or so to build it up. Delaying the profile by about half a span per
    // rest end (hold_spans) gives a fit whose acceleration stays near a_max.
    const double hold_spans = 0.5 * (p - 2);
    const double start_hold = r0 < 0.05 && start.acceleration_mps2.norm() < 0.05 * a_max ? hold_spans : 0.0;
    const double end_hold = hold_spans;
    const double want = std::ceil(profile_time / dt0 + start_hold + end_hold - 1e-9);
    if (want > options.max_segments) {
      return absl::InvalidArgumentError(absl::StrCat("waypoints: the path needs ", want,
                                                     " segments, more than max_segments = ", options.max_segments));
    }
    segments = std::max(min_segments, static_cast<int>(want));
    const double dt = profile_time / (segments - start_hold - end_hold);
    duration = segments * dt;
    const double delay = start_hold * dt;
    pos_samples.resize(3, segments + 1);
    yaw_samples.resize(1, segments + 1);
    int i = 0;
    for (int j = 0; j <= segments; ++j) {
      const double t = std::clamp(j * dt - delay, 0.0, profile_time);
      while (i + 2 < nodes && time[i + 1] < t) ++i;
      const double span = time[i + 1] - time[i];
      const double f = span > 0 ? std::clamp((t - time[i]) / span, 0.0, 1.0) : 1.0;
      pos_samples.col(j) = node_pos[i] + f * (node_pos[i + 1] - node_pos[i]);
      yaw_samples(0, j) = node_yaw[i] + f * (node_yaw[i + 1] - node_yaw[i]);
    }
    for (int k = 1; k < num_wp; ++k) out.waypoint_times_s[k] = time[wp_node[k]] + delay;
    out.waypoint_times_s.back() = duration;
  }
  const double dt = duration / segments;

  Eigen::MatrixXd start_pos(3, std::min(2, p - 1));
  start_pos.col(0) = start.velocity_mps;
  if (start_pos.cols() > 1) start_pos.col(1) = start.acceleration_mps2;
  const Eigen::MatrixXd end_pos = Eigen::MatrixXd::Zero(3, p - 1);
  ASSIGN_OR_RETURN(out.trajectory.position, FitUniformBSpline(pos_samples, p, dt, start_pos, end_pos));
  const int py = options.yaw_degree;
  Eigen::MatrixXd start_yaw = Eigen::MatrixXd::Zero(1, py - 1);
  if (py > 1) start_yaw(0, 0) = start.yaw_rate_radps;
  const Eigen::MatrixXd end_yaw = Eigen::MatrixXd::Zero(1, py - 1);
  ASSIGN_OR_RETURN(out.trajectory.yaw, FitUniformBSpline(yaw_samples, py, dt, start_yaw, end_yaw));
  return out;
}

}  // namespace predrecon::planner
