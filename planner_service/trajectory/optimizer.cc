#include "planner_service/trajectory/optimizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/status_macros.h"
#include "planner_service/astar.h"
#include "planner_service/trajectory/internal/lbfgs.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

bool PositiveFinite(double v) { return std::isfinite(v) && v > 0; }

// A point of the curve as fixed weights on the control points of one segment.
struct CurvePoint {
  int segment = 0;
  double weights[kMaxBSplineDegree + 1] = {};
};

CurvePoint MakeCurvePoint(int degree, int segments, double param) {
  CurvePoint c;
  const double x = std::clamp(param, 0.0, static_cast<double>(segments));
  c.segment = std::min(static_cast<int>(std::floor(x)), segments - 1);
  UniformBasisWeights(degree, x - c.segment, 0, 1.0, c.weights);
  return c;
}

template <int R>
using ControlPoints = Eigen::Matrix<double, R, Eigen::Dynamic>;
template <int R>
using Point = Eigen::Matrix<double, R, 1>;

// Sum of third differences squared (jerk smoothness, Zhou et al. 2019) of the
// columns of `q`, with its gradient added to `grad`.
template <int R>
double SmoothnessCost(const ControlPoints<R>& q, double weight, ControlPoints<R>* grad) {
  double cost = 0.0;
  const Eigen::Index n = q.cols();
  for (Eigen::Index i = 0; i + 3 < n; ++i) {
    const Point<R> j = q.col(i + 3) - 3.0 * q.col(i + 2) + 3.0 * q.col(i + 1) - q.col(i);
    cost += weight * j.squaredNorm();
    const Point<R> g = 2.0 * weight * j;
    grad->col(i + 3) += g;
    grad->col(i + 2) -= 3.0 * g;
    grad->col(i + 1) += 3.0 * g;
    grad->col(i) -= g;
  }
  return cost;
}

// max(0, |v|^2 / limit^2 - 1)^2 over the first (order 1) or second (order 2)
// differences of the columns of `q` divided by dt^order (the velocity or
// acceleration control points), with the gradient.
template <int R>
double FeasibilityCost(const ControlPoints<R>& q, int order, double dt, double limit, double weight,
                       ControlPoints<R>* grad) {
  double cost = 0.0;
  const Eigen::Index n = q.cols();
  const double inv = order == 1 ? 1.0 / dt : 1.0 / (dt * dt);
  const double inv_lim2 = 1.0 / (limit * limit);
  for (Eigen::Index i = 0; i + order < n; ++i) {
    const Point<R> v = order == 1 ? Point<R>((q.col(i + 1) - q.col(i)) * inv)
                                  : Point<R>((q.col(i + 2) - 2.0 * q.col(i + 1) + q.col(i)) * inv);
    const double r = v.squaredNorm() * inv_lim2 - 1.0;
    if (r <= 0) continue;
    cost += weight * r * r;
    const Point<R> dv = (weight * 4.0 * r * inv_lim2 * inv) * v;
    if (order == 1) {
      grad->col(i + 1) += dv;
      grad->col(i) -= dv;
    } else {
      grad->col(i + 2) += dv;
      grad->col(i + 1) -= 2.0 * dv;
      grad->col(i) += dv;
    }
  }
  return cost;
}

// Attraction of curve points to targets: sum weight |C - target|^2.
template <int R>
double AttractionCost(const ControlPoints<R>& q, int degree, const std::vector<CurvePoint>& points,
                      const ControlPoints<R>& targets, double weight, ControlPoints<R>* grad) {
  double cost = 0.0;
  for (std::size_t k = 0; k < points.size(); ++k) {
    const CurvePoint& c = points[k];
    Point<R> e = -targets.col(k);
    for (int j = 0; j <= degree; ++j) e += c.weights[j] * q.col(c.segment + j);
    cost += weight * e.squaredNorm();
    for (int j = 0; j <= degree; ++j) grad->col(c.segment + j) += (2.0 * weight * c.weights[j]) * e;
  }
  return cost;
}

// The position cost of the file comment, on the full control point matrix.
class PositionCost {
 public:
  PositionCost(const TrajectoryProblem& problem, const TrajectoryOptions& options, int degree, int segments,
               std::vector<CurvePoint> waypoints, ControlPoints<3> waypoint_targets)
      : problem_(problem),
        options_(options),
        degree_(degree),
        waypoints_(std::move(waypoints)),
        targets_(std::move(waypoint_targets)) {
    const int per = options.clearance_samples_per_segment;
    for (int s = 0; s < segments; ++s) {
      for (int m = 0; m < per; ++m) clearance_points_.push_back(MakeCurvePoint(degree, segments, s + double(m) / per));
    }
    hard_clearance_m_ = problem.clearance_m + options.clearance_buffer_m;
  }

  double Evaluate(const ControlPoints<3>& q, double dt, ControlPoints<3>* grad) const {
    grad->setZero(3, q.cols());
    double cost = SmoothnessCost(q, options_.smoothness_weight, grad);
    cost += FeasibilityCost(q, 1, dt, problem_.limits.max_velocity_mps, options_.feasibility_weight, grad);
    cost += FeasibilityCost(q, 2, dt, problem_.limits.max_acceleration_mps2, options_.feasibility_weight, grad);
    cost += AttractionCost(q, degree_, waypoints_, targets_, options_.waypoint_weight, grad);
    const double wc = options_.clearance_weight;
    const double wh = wc * options_.hard_clearance_weight;
    const double want = problem_.desired_clearance_m;
    Eigen::Vector3d g;
    for (const CurvePoint& c : clearance_points_) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      for (int j = 0; j <= degree_; ++j) p += c.weights[j] * q.col(c.segment + j);
      const double d = problem_.esdf->Distance(p, &g);
      if (d >= want && d >= hard_clearance_m_) continue;
      double dcost_dd = 0.0;
      if (d < want) {
        cost += wc * (want - d) * (want - d);
        dcost_dd -= 2.0 * wc * (want - d);
      }
      if (d < hard_clearance_m_) {
        cost += wh * (hard_clearance_m_ - d) * (hard_clearance_m_ - d);
        dcost_dd -= 2.0 * wh * (hard_clearance_m_ - d);
      }
      for (int j = 0; j <= degree_; ++j) grad->col(c.segment + j) += (dcost_dd * c.weights[j]) * g;
    }
    return cost;
  }

 private:
  const TrajectoryProblem& problem_;
  const TrajectoryOptions& options_;
  int degree_;
  std::vector<CurvePoint> waypoints_;
  ControlPoints<3> targets_;
  std::vector<CurvePoint> clearance_points_;
  double hard_clearance_m_ = 0.0;
};

class YawCost {
 public:
  YawCost(const TrajectoryProblem& problem, const TrajectoryOptions& options, int degree,
          std::vector<CurvePoint> waypoints, ControlPoints<1> targets)
      : problem_(problem),
        options_(options),
        degree_(degree),
        waypoints_(std::move(waypoints)),
        targets_(std::move(targets)) {}

  double Evaluate(const ControlPoints<1>& y, double dt, ControlPoints<1>* grad) const {
    grad->setZero(1, y.cols());
    double cost = SmoothnessCost(y, options_.yaw_smoothness_weight, grad);
    cost += FeasibilityCost(y, 1, dt, problem_.limits.max_yaw_rate_radps, options_.yaw_feasibility_weight, grad);
    cost += AttractionCost(y, degree_, waypoints_, targets_, options_.yaw_waypoint_weight, grad);
    return cost;
  }

 private:
  const TrajectoryProblem& problem_;
  const TrajectoryOptions& options_;
  int degree_;
  std::vector<CurvePoint> waypoints_;
  ControlPoints<1> targets_;
};

// Runs L-BFGS on the columns [fixed, n - fixed) of *q for `cost`.
template <typename Cost, int R>
internal::LbfgsSummary OptimizeFree(const Cost& cost, double dt, int fixed, const TrajectoryOptions& options,
                                    absl::FunctionRef<bool()> should_stop, ControlPoints<R>* q) {
  const int rows = static_cast<int>(q->rows());
  const int free = static_cast<int>(q->cols()) - 2 * fixed;
  Eigen::VectorXd x(rows * free);
  for (int c = 0; c < free; ++c) x.segment(c * rows, rows) = q->col(fixed + c);
  ControlPoints<R> work = *q;
  ControlPoints<R> grad(rows, q->cols());
  auto f = [&](const Eigen::VectorXd& v, Eigen::VectorXd* g) {
    for (int c = 0; c < free; ++c) work.col(fixed + c) = v.segment(c * rows, rows);
    const double value = cost.Evaluate(work, dt, &grad);
    for (int c = 0; c < free; ++c) g->segment(c * rows, rows) = grad.col(fixed + c);
    return value;
  };
  internal::LbfgsOptions lo;
  lo.memory = options.lbfgs_memory;
  lo.max_iterations = options.max_iterations;
  lo.first_step = 0.05;
  const internal::LbfgsSummary s = internal::MinimizeLbfgs(f, &x, lo, should_stop);
  for (int c = 0; c < free; ++c) q->col(fixed + c) = x.segment(c * rows, rows);
  return s;
}

struct Splines {
  ControlPoints<3> q;  // position control points
  ControlPoints<1> y;  // yaw control points
  int p = 3;
  int py = 3;
  double dt = 1.0;
  int segments() const { return static_cast<int>(q.cols()) - p; }
};

// Sets the first and last `degree` control points from the start state and a
// rest state at the goal for the knot span `s.dt`.
void SetBoundary(const TrajectoryProblem& problem, double start_yaw, double goal_yaw, Splines* s) {
  Eigen::MatrixXd start(3, 3);
  start.col(0) = problem.waypoints.front().position_m;
  start.col(1) = problem.start.velocity_mps;
  start.col(2) = problem.start.acceleration_mps2;
  s->q.leftCols(s->p) = BoundaryControlPoints(start.leftCols(std::min(3, s->p)), s->p, s->dt, false);
  s->q.rightCols(s->p) = BoundaryControlPoints(problem.waypoints.back().position_m, s->p, s->dt, true);
  Eigen::MatrixXd ystart(1, 2);
  ystart << start_yaw, problem.start.yaw_rate_radps;
  s->y.leftCols(s->py) = BoundaryControlPoints(ystart.leftCols(std::min(2, s->py)), s->py, s->dt, false);
  s->y.rightCols(s->py) = BoundaryControlPoints(Eigen::MatrixXd::Constant(1, 1, goal_yaw), s->py, s->dt, true);
}

struct Maxima {
  double v = 0.0, a = 0.0, w = 0.0;
};

// Largest speed, acceleration and yaw rate on the curve, `per_segment`
// samples a segment and the end.
Maxima MeasureCurve(const Splines& s, int per_segment) {
  Maxima m;
  const int segments = s.segments();
  double wv[kMaxBSplineDegree + 1], wa[kMaxBSplineDegree + 1], wy[kMaxBSplineDegree + 1];
  for (int seg = 0; seg < segments; ++seg) {
    for (int i = 0; i <= per_segment; ++i) {
      if (i == per_segment && seg + 1 < segments) continue;
      const double u = static_cast<double>(i) / per_segment;
      UniformBasisWeights(s.p, u, 1, s.dt, wv);
      UniformBasisWeights(s.p, u, 2, s.dt, wa);
      UniformBasisWeights(s.py, u, 1, s.dt, wy);
      Eigen::Vector3d v = Eigen::Vector3d::Zero(), a = Eigen::Vector3d::Zero();
      for (int j = 0; j <= s.p; ++j) {
        v += wv[j] * s.q.col(seg + j);
        a += wa[j] * s.q.col(seg + j);
      }
      double w = 0.0;
      for (int j = 0; j <= s.py; ++j) w += wy[j] * s.y(0, seg + j);
      m.v = std::max(m.v, v.norm());
      m.a = std::max(m.a, a.norm());
      m.w = std::max(m.w, std::abs(w));
    }
  }
  return m;
}

// The time scale factor that brings the measured maxima to the limits
// (velocity and yaw rate scale with 1/k, acceleration with 1/k^2). Limits
// below the start state's own values are raised to them: time cannot fix those.
double RetimeFactor(const TrajectoryProblem& problem, const Splines& s) {
  const Maxima m = MeasureCurve(s, 8);
  const double v_lim = std::max(problem.limits.max_velocity_mps, problem.start.velocity_mps.norm());
  const double a_lim = std::max(problem.limits.max_acceleration_mps2, problem.start.acceleration_mps2.norm());
  const double w_lim = std::max(problem.limits.max_yaw_rate_radps, std::abs(problem.start.yaw_rate_radps));
  return std::max({m.v / v_lim, std::sqrt(m.a / a_lim), m.w / w_lim});
}

constexpr const char* kUnseenNearStart = "unknown space near the drone (not yet seen)";

const char* TraversalFailure(const VoxelMap& map, const Esdf& esdf, const TrajectoryProblem& problem,
                             const PathFinder& finder, const Eigen::Vector3d& p, bool blind, double* clearance) {
  const Eigen::Vector3i v = map.VoxelIndex(p);
  *clearance = -1.0;
  if (!map.InMap(v)) return "outside the map";
  const VoxelState state = map.State(v);
  if (state == VoxelState::kOccupied) return "occupied";
  if (state == VoxelState::kUnknown && !problem.unknown_is_free) return "unknown space";
  if (state == VoxelState::kUnknown && problem.known_free_radius_m > 0 &&
      (p - problem.waypoints.front().position_m).norm() <= problem.known_free_radius_m) {
    return kUnseenNearStart;
  }
  if (problem.forbidden && problem.forbidden(p)) return "inside the predicted building (S_I)";
  if (blind && finder.BlindUnknown(p)) {
    return "unknown space next to the building that a climb or descent this steep cannot see before it gets there";
  }
  *clearance = esdf.VoxelDistance(v);
  return "too close to an obstacle";
}

}  // namespace

absl::Status TrajectoryProblem::Validate() const {
  if (waypoints.size() < 2) return absl::InvalidArgumentError("waypoints: need at least 2 (start and goal)");
  for (std::size_t k = 0; k < waypoints.size(); ++k) {
    if (!waypoints[k].position_m.allFinite() || !std::isfinite(waypoints[k].yaw_rad)) {
      return absl::InvalidArgumentError(absl::StrCat("waypoints[", k, "]: must be finite"));
    }
  }
  if (!start.velocity_mps.allFinite()) return absl::InvalidArgumentError("start.velocity_mps: must be finite");
  if (!start.acceleration_mps2.allFinite()) {
    return absl::InvalidArgumentError("start.acceleration_mps2: must be finite");
  }
  if (!std::isfinite(start.yaw_rate_radps)) return absl::InvalidArgumentError("start.yaw_rate_radps: must be finite");
  if (map == nullptr) return absl::InvalidArgumentError("map: must be set");
  if (esdf == nullptr) return absl::InvalidArgumentError("esdf: must be set");
  RETURN_IF_ERROR(limits.Validate());
  if (!std::isfinite(clearance_m) || clearance_m < 0) {
    return absl::InvalidArgumentError("clearance_m: must be finite and >= 0");
  }
  if (clearance_m > esdf->max_distance_m()) {
    return absl::InvalidArgumentError(absl::StrCat("clearance_m: ", clearance_m, " exceeds the ESDF's max_distance_m ",
                                                   esdf->max_distance_m(), " (it could never be verified)"));
  }
  if (!std::isfinite(desired_clearance_m) || desired_clearance_m < clearance_m) {
    return absl::InvalidArgumentError("desired_clearance_m: must be finite and >= clearance_m");
  }
  if (!std::isfinite(validation_clearance_m) || validation_clearance_m < 0 || validation_clearance_m > clearance_m) {
    return absl::InvalidArgumentError("validation_clearance_m: must be in [0, clearance_m]");
  }
  return absl::OkStatus();
}

absl::Status TrajectoryOptions::Validate() const {
  RETURN_IF_ERROR(spline.Validate());
  const std::pair<const char*, double> weights[] = {
      {"smoothness_weight", smoothness_weight},         {"clearance_weight", clearance_weight},
      {"hard_clearance_weight", hard_clearance_weight}, {"clearance_buffer_m", clearance_buffer_m},
      {"feasibility_weight", feasibility_weight},       {"waypoint_weight", waypoint_weight},
      {"yaw_smoothness_weight", yaw_smoothness_weight}, {"yaw_feasibility_weight", yaw_feasibility_weight},
      {"yaw_waypoint_weight", yaw_waypoint_weight}};
  for (const auto& [name, value] : weights) {
    if (!std::isfinite(value) || value < 0)
      return absl::InvalidArgumentError(absl::StrCat(name, ": must be finite and >= 0"));
  }
  if (smoothness_weight <= 0) return absl::InvalidArgumentError("smoothness_weight: must be > 0");
  if (yaw_smoothness_weight <= 0) return absl::InvalidArgumentError("yaw_smoothness_weight: must be > 0");
  if (clearance_samples_per_segment < 1 || clearance_samples_per_segment > 16) {
    return absl::InvalidArgumentError("clearance_samples_per_segment: must be in [1, 16]");
  }
  if (lbfgs_memory < 1 || lbfgs_memory > 64) return absl::InvalidArgumentError("lbfgs_memory: must be in [1, 64]");
  if (max_iterations < 1) return absl::InvalidArgumentError("max_iterations: must be >= 1");
  if (time_budget <= absl::ZeroDuration()) return absl::InvalidArgumentError("time_budget: must be > 0");
  if (max_retime_rounds < 0 || max_retime_rounds > 20) {
    return absl::InvalidArgumentError("max_retime_rounds: must be in [0, 20]");
  }
  if (!PositiveFinite(retime_tolerance) || retime_tolerance >= 0.5) {
    return absl::InvalidArgumentError("retime_tolerance: must be in (0, 0.5)");
  }
  if (!PositiveFinite(validation_period_s))
    return absl::InvalidArgumentError("validation_period_s: must be finite and > 0");
  if (!std::isfinite(limit_tolerance) || limit_tolerance < 0) {
    return absl::InvalidArgumentError("limit_tolerance: must be finite and >= 0");
  }
  if (!PositiveFinite(sample_period_s)) return absl::InvalidArgumentError("sample_period_s: must be finite and > 0");
  return absl::OkStatus();
}

const char* TrajectoryStatusName(TrajectoryStatus status) {
  switch (status) {
    case TrajectoryStatus::kOk:
      return "ok";
    case TrajectoryStatus::kInfeasible:
      return "infeasible (best effort)";
    case TrajectoryStatus::kCollision:
      return "collision";
    case TrajectoryStatus::kFailed:
      return "failed";
  }
  return "?";
}

const char* TrajectoryTerminationName(TrajectoryTermination termination) {
  switch (termination) {
    case TrajectoryTermination::kConverged:
      return "converged";
    case TrajectoryTermination::kIterationLimit:
      return "iteration limit";
    case TrajectoryTermination::kStalled:
      return "stalled";
    case TrajectoryTermination::kTimeBudget:
      return "time budget";
    case TrajectoryTermination::kStopCondition:
      return "stop condition";
  }
  return "?";
}

namespace {

absl::StatusOr<TrajectoryResult> OptimizeOnce(const TrajectoryProblem& problem, const TrajectoryOptions& options,
                                              const StopCondition& stop) {
  const Clock::time_point t0 = Clock::now();
  RETURN_IF_ERROR(options.Validate());
  RETURN_IF_ERROR(problem.Validate());
  const absl::Time budget_end =
      options.time_budget == absl::InfiniteDuration() ? absl::InfiniteFuture() : absl::Now() + options.time_budget;

  TrajectoryResult result;
  TrajectorySummary& summary = result.summary;
  ASSIGN_OR_RETURN(WaypointSpline initial,
                   SplineFromWaypoints(problem.waypoints, problem.start, problem.limits, options.spline));
  Splines s;
  s.p = options.spline.degree;
  s.py = options.spline.yaw_degree;
  s.dt = initial.trajectory.knot_span_s();
  s.q = initial.trajectory.position.control_points();
  s.y = initial.trajectory.yaw.control_points();
  const int segments = s.segments();
  const double min_dt = 0.5 * s.dt;
  summary.initial_duration_s = initial.trajectory.duration_s();
  const double start_yaw = initial.waypoint_yaws_rad.front();
  const double goal_yaw = initial.waypoint_yaws_rad.back();

  // Waypoints as curve parameters (knot units: invariant under re-timing).
  const int num_wp = static_cast<int>(problem.waypoints.size());
  std::vector<double> wp_param(num_wp);
  for (int k = 0; k < num_wp; ++k) wp_param[k] = initial.waypoint_times_s[k] / s.dt;
  std::vector<CurvePoint> wp_points, wp_yaw_points;
  ControlPoints<3> wp_targets(3, std::max(0, num_wp - 2));
  ControlPoints<1> wp_yaw_targets(1, std::max(0, num_wp - 2));
  for (int k = 1; k + 1 < num_wp; ++k) {
    wp_points.push_back(MakeCurvePoint(s.p, segments, wp_param[k]));
    wp_yaw_points.push_back(MakeCurvePoint(s.py, segments, wp_param[k]));
    wp_targets.col(k - 1) = problem.waypoints[k].position_m;
    wp_yaw_targets(0, k - 1) = initial.waypoint_yaws_rad[k];
  }
  const PositionCost position_cost(problem, options, s.p, segments, std::move(wp_points), std::move(wp_targets));
  const YawCost yaw_cost(problem, options, s.py, std::move(wp_yaw_points), std::move(wp_yaw_targets));

  ControlPoints<3> grad;
  SetBoundary(problem, start_yaw, goal_yaw, &s);
  summary.initial_cost = summary.final_cost = position_cost.Evaluate(s.q, s.dt, &grad);

  // Optimisation rounds with re-timing.
  bool stopped = false;
  auto should_stop = [&]() {
    if (stop.ShouldStop() || absl::Now() >= budget_end) {
      stopped = true;
      return true;
    }
    return false;
  };
  auto note_stop = [&]() {
    summary.cut_short = true;
    summary.termination =
        stop.ShouldStop() ? TrajectoryTermination::kStopCondition : TrajectoryTermination::kTimeBudget;
  };
  const Clock::time_point opt_start = Clock::now();
  for (int round = 0;; ++round) {
    SetBoundary(problem, start_yaw, goal_yaw, &s);
    if (should_stop()) {
      note_stop();
      break;
    }
    const internal::LbfgsSummary ps = OptimizeFree(position_cost, s.dt, s.p, options, should_stop, &s.q);
    summary.iterations += ps.iterations;
    summary.evaluations += ps.evaluations;
    summary.final_cost = ps.final_cost;
    if (ps.termination == internal::LbfgsTermination::kNonFinite) {
      summary.status = TrajectoryStatus::kFailed;
      summary.message = "the trajectory cost is not finite";
      summary.time_ms = MsSince(t0);
      return result;
    }
    // Yaw is cheap; it runs even when the position run used up the budget.
    const internal::LbfgsSummary ys = OptimizeFree(
        yaw_cost, s.dt, s.py, options, [&]() { return stop.ShouldStop(); }, &s.y);
    summary.iterations += ys.iterations;
    summary.evaluations += ys.evaluations;
    ++summary.rounds;
    switch (ps.termination) {
      case internal::LbfgsTermination::kGradient:
      case internal::LbfgsTermination::kCost:
        summary.termination = TrajectoryTermination::kConverged;
        break;
      case internal::LbfgsTermination::kIterations:
        summary.termination = TrajectoryTermination::kIterationLimit;
        break;
      case internal::LbfgsTermination::kLineSearchFailed:
        summary.termination = TrajectoryTermination::kStalled;
        break;
      default:
        break;
    }
    if (stopped) {
      note_stop();
      break;
    }
    const double k = RetimeFactor(problem, s);
    const bool too_fast = k > 1.0 + options.retime_tolerance;
    const bool too_slow = options.shrink_to_limits && k < 1.0 - options.retime_tolerance && s.dt > min_dt;
    if ((!too_fast && !too_slow) || round >= options.max_retime_rounds) break;
    s.dt = std::max(min_dt, s.dt * k * 1.002);
  }
  summary.optimization_time_ms = MsSince(opt_start);

  // Last pure re-timing: the limits hold (up to the start state's effect).
  for (int fix = 0; fix < 8; ++fix) {
    SetBoundary(problem, start_yaw, goal_yaw, &s);
    const double k = RetimeFactor(problem, s);
    if (k > 1.0) {
      // The start state does not scale with the span, so the maxima near the
      // start may fall more slowly than 1/k: escalate.
      s.dt *= std::pow(k, 1 + fix) * 1.002;
    } else if (options.shrink_to_limits && k < 1.0 - options.retime_tolerance && s.dt > min_dt) {
      s.dt = std::max(min_dt, s.dt * k * 1.002);
    } else {
      break;
    }
  }
  SetBoundary(problem, start_yaw, goal_yaw, &s);
  // A diverged optimisation (non-finite control points, or retiming that
  // ran away) is a failed trajectory, not an error of the request.
  // (A curve timed 10 times slower than the initial one, which keeps the
  // limits, has run away too: the re-timing found no span that fits.)
  const double initial_dt = initial.trajectory.knot_span_s();
  if (!s.q.allFinite() || !s.y.allFinite() || !std::isfinite(s.dt) || s.dt <= 0.0 || s.dt > 1e3 ||
      s.dt > 10.0 * initial_dt) {
    summary.status = TrajectoryStatus::kFailed;
    summary.diverged = true;
    summary.message = "the optimisation diverged (non-finite control points or knot span)";
    summary.time_ms = MsSince(t0);
    return result;
  }

  ASSIGN_OR_RETURN(result.trajectory.position, UniformBSpline::Create(s.q, s.p, s.dt));
  ASSIGN_OR_RETURN(result.trajectory.yaw, UniformBSpline::Create(s.y, s.py, s.dt));
  const SplineTrajectory& traj = result.trajectory;
  const double duration = traj.duration_s();
  summary.num_control_points = static_cast<int>(s.q.cols());
  summary.knot_span_s = s.dt;
  summary.duration_s = duration;
  result.waypoint_times_s.resize(num_wp);
  for (int k = 0; k < num_wp; ++k) {
    result.waypoint_times_s[k] = std::min(wp_param[k] * s.dt, duration);
    const double t = result.waypoint_times_s[k];
    summary.max_waypoint_error_m =
        std::max(summary.max_waypoint_error_m, (traj.Position(t) - problem.waypoints[k].position_m).norm());
    summary.max_waypoint_yaw_error_rad =
        std::max(summary.max_waypoint_yaw_error_rad, YawDistance(traj.Yaw(t), problem.waypoints[k].yaw_rad));
  }

  // Validation.
  PathOptions path_options;
  const double check_clearance = problem.validation_clearance_m > 0 ? problem.validation_clearance_m : problem.clearance_m;
  path_options.clearance_m = check_clearance;
  path_options.unknown_is_free = problem.unknown_is_free;
  path_options.known_free_center_m = problem.waypoints.front().position_m;
  path_options.known_free_radius_m = problem.known_free_radius_m;
  path_options.forbidden = problem.forbidden;
  path_options.blind = problem.blind;
  const PathFinder finder(problem.map, problem.esdf, path_options);
  // A drone already nearer an obstacle than check_clearance (the map grew
  // round it, or it was pushed there) may still leave: until the curve first
  // reaches check_clearance, within its first kEscapeRun_m, a sample passes at
  // the start's own clearance less kEscapeSlack_m, never nearer. Without it
  // every plan failed at t = 0 ("too close to an obstacle") and the mission
  // stopped there (village_house without the SPM, start 30 deg: 15 plans in a
  // row at 0.28 m of 0.30 m).
  constexpr double kEscapeSlack_m = 0.02;
  constexpr double kEscapeRun_m = 1.0;
  double run_m = 0.0;
  const Eigen::Vector3i start_voxel = problem.map->VoxelIndex(traj.Position(0.0));
  const double start_clearance =
      problem.map->InMap(start_voxel) ? problem.esdf->VoxelDistance(start_voxel) : check_clearance;
  bool escaping = start_clearance < check_clearance;
  PathOptions escape_options = path_options;
  escape_options.clearance_m = std::max(0.0, start_clearance - kEscapeSlack_m);
  const PathFinder escape_finder(problem.map, problem.esdf, escape_options);
  const double v_tol = problem.limits.max_velocity_mps * (1 + options.limit_tolerance);
  const double a_tol = problem.limits.max_acceleration_mps2 * (1 + options.limit_tolerance);
  const double w_tol = problem.limits.max_yaw_rate_radps * (1 + options.limit_tolerance);
  const int count = static_cast<int>(std::ceil(duration / options.validation_period_s - 1e-9)) + 1;
  summary.min_clearance_m = std::numeric_limits<double>::infinity();
  bool collision = false, infeasible = false;
  std::string infeasible_message;
  double infeasible_time = -1;
  Eigen::Vector3d infeasible_position = Eigen::Vector3d::Zero();
  Eigen::Vector3d prev = traj.Position(0.0);
  // Whether a step is blind (BlindMoves) is judged over the last
  // kBlindBaseline_m of the curve, not the step itself: near a hover the
  // steps are millimetres long and point anywhere.
  constexpr double kBlindBaseline_m = 0.5;
  std::vector<Eigen::Vector3d> recent = {prev};
  std::size_t anchor = 0;
  for (int i = 0; i < count; ++i) {
    const double t = std::min(i * options.validation_period_s, duration);
    const Eigen::Vector3d p = traj.Position(t);
    const double v = traj.Velocity(t).norm();
    const double a = traj.Acceleration(t).norm();
    const double w = std::abs(traj.YawRate(t));
    summary.max_velocity_mps = std::max(summary.max_velocity_mps, v);
    summary.max_acceleration_mps2 = std::max(summary.max_acceleration_mps2, a);
    summary.max_yaw_rate_radps = std::max(summary.max_yaw_rate_radps, w);
    summary.min_clearance_m = std::min(summary.min_clearance_m, problem.esdf->Distance(p));
    if (!infeasible && (v > v_tol || a > a_tol || w > w_tol)) {
      infeasible = true;
      infeasible_time = t;
      infeasible_position = p;
      infeasible_message = absl::StrFormat(
          "limits exceeded at t = %.2f s (%.2f, %.2f, %.2f): speed %.3f m/s (max %.3f), acceleration %.3f m/s^2 "
          "(max %.3f), yaw rate %.3f rad/s (max %.3f)",
          t, p.x(), p.y(), p.z(), v, problem.limits.max_velocity_mps, a, problem.limits.max_acceleration_mps2, w,
          problem.limits.max_yaw_rate_radps);
    }
    if (i > 0) recent.push_back(p);
    while (anchor + 1 < recent.size() && (p - recent[anchor + 1]).norm() >= kBlindBaseline_m) ++anchor;
    const Eigen::Vector3d direction = p - recent[anchor];
    if (i > 0) run_m += (p - prev).norm();
    escaping = escaping && run_m <= kEscapeRun_m;
    const PathFinder& check = escaping ? escape_finder : finder;  // (escaping changes below)
    const bool checked_as_escape = escaping;
    const bool free = i == 0 ? check.Traversable(p) : check.SegmentFree(prev, p, direction);
    if (escaping && free) {
      const Eigen::Vector3i v = problem.map->VoxelIndex(p);
      escaping = !(problem.map->InMap(v) && problem.esdf->VoxelDistance(v) >= check_clearance);
    }
    if (!collision && !free) {
      // The first point that fails, as SegmentFree samples it.
      const Eigen::Vector3d a_m = i == 0 ? p : prev;
      const double len = (p - a_m).norm();
      const int steps = std::max(1, static_cast<int>(std::ceil(len / (0.5 * problem.map->resolution()))));
      Eigen::Vector3d bad = p;
      double frac = 1.0;
      for (int j = 0; j <= steps; ++j) {
        const Eigen::Vector3d q = a_m + (p - a_m) * (static_cast<double>(j) / steps);
        if (!check.Traversable(q, direction)) {
          bad = q;
          frac = static_cast<double>(j) / steps;
          break;
        }
      }
      collision = true;
      const double t_prev = i == 0 ? t : std::min((i - 1) * options.validation_period_s, duration);
      summary.failure_time_s = t_prev + frac * (t - t_prev);
      summary.failure_position_m = bad;
      double clearance = -1;
      const char* why = TraversalFailure(*problem.map, *problem.esdf, problem, check, bad,
                                         problem.blind.enabled() && problem.blind.IsBlind(direction), &clearance);
      summary.unseen_near_start = why == kUnseenNearStart;
      summary.message = absl::StrFormat("not traversable at t = %.2f s (%.2f, %.2f, %.2f): %s", summary.failure_time_s,
                                        bad.x(), bad.y(), bad.z(), why);
      if (clearance >= 0) {
        absl::StrAppendFormat(&summary.message, " (clearance %.2f m < %.2f m%s)", clearance,
                              checked_as_escape ? escape_options.clearance_m : check_clearance,
                              checked_as_escape ? ", nearer than the start" : "");
      }
    }
    prev = p;
  }
  if (collision) {
    summary.status = TrajectoryStatus::kCollision;
    if (infeasible) absl::StrAppend(&summary.message, "; ", infeasible_message);
  } else if (infeasible) {
    summary.status = TrajectoryStatus::kInfeasible;
    summary.message = infeasible_message;
    summary.failure_time_s = infeasible_time;
    summary.failure_position_m = infeasible_position;
  } else {
    summary.status = TrajectoryStatus::kOk;
  }
  result.samples = SampleTrajectory(traj, options.sample_period_s);
  summary.time_ms = MsSince(t0);
  return result;
}

}  // namespace

absl::StatusOr<TrajectoryResult> OptimizeTrajectory(const TrajectoryProblem& problem, const TrajectoryOptions& options,
                                                    const StopCondition& stop) {
  ASSIGN_OR_RETURN(TrajectoryResult result, OptimizeOnce(problem, options, stop));
  // The drone's acceleration now is the curve's first boundary condition.
  // Held over knot spans the re-timing stretched, it can make the curve the
  // faster the slower it is timed (a drone at its acceleration limit, turning
  // away from the path): the re-timing then runs away. Plan from half that
  // acceleration, then from none; the tracking controller takes up the
  // difference, as it does the offset of any new trajectory.
  double elapsed_ms = result.summary.time_ms;
  for (double scale : {0.5, 0.0}) {
    const bool beyond_limits = result.summary.diverged || result.summary.status == TrajectoryStatus::kInfeasible;
    if (!beyond_limits || !(problem.start.acceleration_mps2.squaredNorm() > 0)) break;
    TrajectoryProblem gentler = problem;
    gentler.start.acceleration_mps2 *= scale;
    ASSIGN_OR_RETURN(result, OptimizeOnce(gentler, options, stop));
    elapsed_ms += result.summary.time_ms;
    result.summary.start_acceleration_scale = scale;
    if (!result.ok()) {
      absl::StrAppendFormat(&result.summary.message,
                            " (planned from %g of the drone's acceleration of %.2f m/s^2: from all of it the "
                            "limits could not be kept)",
                            scale, problem.start.acceleration_mps2.norm());
    }
  }
  result.summary.time_ms = elapsed_ms;
  return result;
}

bool CutToSafePrefix(TrajectoryResult* r, double decel_mps2,
                     const std::function<bool(const Eigen::Vector3d&, const Eigen::Vector3d&)>& segment_free) {
  const SampledTrajectory& in = r->samples;
  const double t_cut = r->summary.failure_time_s - kPrefixMargin_s;
  if (r->summary.status != TrajectoryStatus::kCollision || t_cut < kMinPrefix_s || in.positions_m.size() < 2 ||
      !(in.period_s > 0) || !(decel_mps2 > 0)) {
    return false;
  }
  SampledTrajectory s;
  s.period_s = in.period_s;
  const std::size_t keep = std::min(in.positions_m.size(), static_cast<std::size_t>(t_cut / in.period_s) + 1);
  s.positions_m.assign(in.positions_m.begin(), in.positions_m.begin() + keep);
  s.velocities_mps.assign(in.velocities_mps.begin(), in.velocities_mps.begin() + keep);
  s.yaws_rad.assign(in.yaws_rad.begin(), in.yaws_rad.begin() + keep);
  const Eigen::Vector3d p0 = s.positions_m.back(), v0 = s.velocities_mps.back();
  const double stop_s = v0.norm() / decel_mps2;
  Eigen::Vector3d prev = p0;
  for (double t = s.period_s; stop_s > 0; t += s.period_s) {
    const double tt = std::min(t, stop_s);
    const Eigen::Vector3d p = p0 + v0 * (tt - tt * tt / (2.0 * stop_s));
    if (!segment_free(prev, p)) return false;
    s.positions_m.push_back(p);
    s.velocities_mps.push_back(v0 * (1.0 - tt / stop_s));
    s.yaws_rad.push_back(s.yaws_rad.back());
    prev = p;
    if (tt >= stop_s) break;
  }
  s.velocities_mps.back().setZero();
  r->samples = std::move(s);
  r->summary.message = absl::StrFormat("flown for its first %.1f s, stopping there; beyond: %s",
                                       (r->samples.positions_m.size() - 1) * r->samples.period_s, r->summary.message);
  r->summary.duration_s = (r->samples.positions_m.size() - 1) * r->samples.period_s;
  r->summary.status = TrajectoryStatus::kOk;
  return true;
}

}  // namespace predrecon::planner
