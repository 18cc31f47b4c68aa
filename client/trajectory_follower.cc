// Following a planned trajectory: samples or B-splines to reference points.
#include "client/trajectory_follower.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/geometry.h"

namespace predrecon::client {
namespace {

bool AllFinite(const google::protobuf::RepeatedField<double>& values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

// Cox-de Boor on the uniform knots t_k = (k - p) dt, k = 0..n + p.
template <typename T>
T DeBoor(const std::vector<T>& cp, int p, double dt, double tau) {
  const int n = static_cast<int>(cp.size());
  const int segments = n - p;
  double u = tau / dt;  // in knot units, in [0, segments]
  u = std::clamp(u, 0.0, static_cast<double>(segments));
  int s = std::min(static_cast<int>(std::floor(u)), segments - 1);  // segment, uses cp[s .. s + p]
  std::vector<T> d(cp.begin() + s, cp.begin() + s + p + 1);
  // Knot k (0-based) sits at (k - p) in knot units; segment s spans knots s + p .. s + p + 1.
  for (int r = 1; r <= p; ++r) {
    for (int j = p; j >= r; --j) {
      const int i = s + j;  // control point index
      const double left = static_cast<double>(i - p);        // knot i, in units
      const double right = static_cast<double>(i + 1 + p - r) - p;  // knot i + p + 1 - r
      const double alpha = (u - left) / (right - left);
      d[j] = (1.0 - alpha) * d[j - 1] + alpha * d[j];
    }
  }
  return d[p];
}

}  // namespace

Eigen::Vector3d EvaluateUniformBSpline(const std::vector<Eigen::Vector3d>& cp, int degree, double knot_span_s,
                                       double tau_s, int order) {
  if (order == 0) return DeBoor(cp, degree, knot_span_s, tau_s);
  if (degree == 0) return Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> d(cp.size() - 1);
  for (std::size_t i = 0; i + 1 < cp.size(); ++i) d[i] = (cp[i + 1] - cp[i]) / knot_span_s;
  return EvaluateUniformBSpline(d, degree - 1, knot_span_s, tau_s, order - 1);
}

absl::StatusOr<TrajectoryReference> TrajectoryReference::Create(const v1::Trajectory& t) {
  TrajectoryReference r;
  r.start_s_ = t.start_time_s();
  r.duration_s_ = t.duration_s();
  if (!std::isfinite(r.start_s_) || !std::isfinite(r.duration_s_) || r.duration_s_ < 0) {
    return absl::InvalidArgumentError("trajectory: start_time_s and duration_s must be finite, duration >= 0");
  }
  const int samples = t.sample_yaws_rad_size();
  if (samples > 0) {
    if (t.sample_positions_m_size() != 3 * samples || t.sample_velocities_mps_size() != 3 * samples) {
      return absl::InvalidArgumentError(
          absl::StrCat("trajectory: ", samples, " sample yaws but ", t.sample_positions_m_size(),
                       " position and ", t.sample_velocities_mps_size(), " velocity values (want 3 each)"));
    }
    if (!(t.sample_period_s() > 0) || !std::isfinite(t.sample_period_s())) {
      return absl::InvalidArgumentError("trajectory.sample_period_s: must be > 0");
    }
    if (!AllFinite(t.sample_positions_m()) || !AllFinite(t.sample_velocities_mps()) ||
        !AllFinite(t.sample_yaws_rad())) {
      return absl::InvalidArgumentError("trajectory: a sample is not finite");
    }
    r.period_s_ = t.sample_period_s();
    for (int k = 0; k < samples; ++k) {
      r.positions_m_.emplace_back(t.sample_positions_m(3 * k), t.sample_positions_m(3 * k + 1),
                                  t.sample_positions_m(3 * k + 2));
      r.velocities_mps_.emplace_back(t.sample_velocities_mps(3 * k), t.sample_velocities_mps(3 * k + 1),
                                     t.sample_velocities_mps(3 * k + 2));
      r.yaws_rad_.push_back(t.sample_yaws_rad(k));
    }
    return r;
  }
  const int p = static_cast<int>(t.degree());
  const int n = t.control_points_m_size() / 3;
  const int py = static_cast<int>(t.yaw_degree());
  const int ny = t.yaw_control_points_rad_size();
  if (t.control_points_m_size() % 3 != 0 || p < 1 || p > 7 || n < p + 1 || !(t.knot_span_s() > 0) ||
      !std::isfinite(t.knot_span_s()) || !AllFinite(t.control_points_m())) {
    return absl::InvalidArgumentError(
        "trajectory: no samples and no valid position spline (degree 1-7, at least degree + 1 control points, "
        "knot_span_s > 0)");
  }
  if (ny > 0 && (py > 7 || ny < py + 1 || ny - py != n - p || !AllFinite(t.yaw_control_points_rad()))) {
    return absl::InvalidArgumentError("trajectory: the yaw spline does not match the position spline");
  }
  r.degree_ = p;
  r.yaw_degree_ = py;
  r.knot_span_s_ = t.knot_span_s();
  for (int i = 0; i < n; ++i) {
    r.control_points_m_.emplace_back(t.control_points_m(3 * i), t.control_points_m(3 * i + 1),
                                     t.control_points_m(3 * i + 2));
  }
  r.yaw_control_points_rad_.assign(t.yaw_control_points_rad().begin(), t.yaw_control_points_rad().end());
  r.duration_s_ = (n - p) * r.knot_span_s_;
  return r;
}

TrajectoryReference TrajectoryReference::Hold(const Eigen::Vector3d& position_m, double yaw_rad) {
  TrajectoryReference r;
  r.hold_ = true;
  r.period_s_ = 1.0;
  r.positions_m_ = {position_m};
  r.velocities_mps_ = {Eigen::Vector3d::Zero()};
  r.yaws_rad_ = {yaw_rad};
  return r;
}

Eigen::Vector3d TrajectoryReference::SplinePosition(double tau, int order) const {
  return EvaluateUniformBSpline(control_points_m_, degree_, knot_span_s_, tau, order);
}

double TrajectoryReference::SplineYaw(double tau) const {
  if (yaw_control_points_rad_.empty()) return 0.0;
  std::vector<Eigen::Vector3d> cp;
  for (double y : yaw_control_points_rad_) cp.emplace_back(y, 0, 0);
  return EvaluateUniformBSpline(cp, yaw_degree_, knot_span_s_, tau).x();
}

ReferencePoint TrajectoryReference::At(double time_s) const {
  ReferencePoint ref;
  if (!positions_m_.empty()) {
    const int last = static_cast<int>(positions_m_.size()) - 1;
    const double u = (time_s - start_s_) / period_s_;
    if (hold_ || last == 0 || u <= 0) {
      ref.position_m = positions_m_.front();
      ref.yaw_rad = NormalizeAngle(yaws_rad_.front());
      ref.velocity_mps = (hold_ || last == 0 || u < 0) ? Eigen::Vector3d::Zero() : velocities_mps_.front();
      return ref;
    }
    if (u >= last || time_s >= end_time_s()) {
      ref.position_m = positions_m_.back();
      ref.yaw_rad = NormalizeAngle(yaws_rad_.back());
      return ref;  // at rest
    }
    const int k = static_cast<int>(std::floor(u));
    const double s = u - k;
    ref.position_m = (1 - s) * positions_m_[k] + s * positions_m_[k + 1];
    ref.velocity_mps = (1 - s) * velocities_mps_[k] + s * velocities_mps_[k + 1];
    ref.yaw_rad = NormalizeAngle(yaws_rad_[k] + s * NormalizeAngle(yaws_rad_[k + 1] - yaws_rad_[k]));
    return ref;
  }
  const double tau = std::clamp(time_s - start_s_, 0.0, duration_s_);
  ref.position_m = SplinePosition(tau, 0);
  ref.velocity_mps = (time_s - start_s_ >= duration_s_ || time_s < start_s_) ? Eigen::Vector3d::Zero()
                                                                              : SplinePosition(tau, 1);
  ref.yaw_rad = NormalizeAngle(SplineYaw(tau));
  return ref;
}

double TrajectoryReference::length_m() const {
  double length = 0.0;
  if (!positions_m_.empty()) {
    for (std::size_t k = 1; k < positions_m_.size(); ++k) length += (positions_m_[k] - positions_m_[k - 1]).norm();
    return length;
  }
  Eigen::Vector3d prev = SplinePosition(0.0, 0);
  for (double tau = 0.05; tau < duration_s_ + 0.05; tau += 0.05) {
    const Eigen::Vector3d p = SplinePosition(std::min(tau, duration_s_), 0);
    length += (p - prev).norm();
    prev = p;
  }
  return length;
}

}  // namespace predrecon::client
