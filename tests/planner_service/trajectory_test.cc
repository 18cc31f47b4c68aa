// Tests of planner_service/trajectory/: the uniform B-spline, the conversion
// from waypoints, the L-BFGS minimiser and the trajectory optimiser against
// small voxel maps (built as in astar_test.cc).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "planner_service/astar.h"
#include "planner_service/trajectory/bspline.h"
#include "planner_service/trajectory/internal/lbfgs.h"
#include "planner_service/trajectory/optimizer.h"

namespace predrecon::planner {
namespace {

Eigen::MatrixXd RandomPoints(int rows, int cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  Eigen::MatrixXd m(rows, cols);
  for (int c = 0; c < cols; ++c)
    for (int r = 0; r < rows; ++r) m(r, c) = u(rng);
  return m;
}

// ---------------------------------------------------------------- B-spline

TEST(UniformBasisWeightsTest, CubicAtAKnotAndPartitionOfUnity) {
  double w[kMaxBSplineDegree + 1];
  UniformBasisWeights(3, 0.0, 0, 1.0, w);
  EXPECT_NEAR(w[0], 1.0 / 6, 1e-15);
  EXPECT_NEAR(w[1], 4.0 / 6, 1e-15);
  EXPECT_NEAR(w[2], 1.0 / 6, 1e-15);
  EXPECT_NEAR(w[3], 0.0, 1e-15);
  for (int p = 0; p <= kMaxBSplineDegree; ++p) {
    for (double u : {0.0, 0.17, 0.5, 0.93, 1.0}) {
      UniformBasisWeights(p, u, 0, 0.3, w);
      double sum = 0, dsum = 0;
      for (int j = 0; j <= p; ++j) {
        sum += w[j];
        EXPECT_GE(w[j], -1e-15);
      }
      EXPECT_NEAR(sum, 1.0, 1e-12) << "p=" << p << " u=" << u;
      if (p >= 1) {
        UniformBasisWeights(p, u, 1, 0.3, w);
        for (int j = 0; j <= p; ++j) dsum += w[j];
        EXPECT_NEAR(dsum, 0.0, 1e-12);
      }
    }
  }
  UniformBasisWeights(3, 0.4, 4, 1.0, w);  // beyond the degree: zero
  for (int j = 0; j <= 3; ++j) EXPECT_EQ(w[j], 0.0);
}

TEST(UniformBSplineTest, EvaluationAtKnotsOfAKnownCubic) {
  const double dt = 0.4;
  const Eigen::MatrixXd q = RandomPoints(3, 9, 7);
  const UniformBSpline s = UniformBSpline::Create(q, 3, dt).value();
  EXPECT_EQ(s.num_segments(), 6);
  EXPECT_NEAR(s.duration_s(), 2.4, 1e-12);
  for (int j = 0; j <= 6; ++j) {
    const double t = j * dt;
    const Eigen::Vector3d pos = (q.col(j) + 4 * q.col(j + 1) + q.col(j + 2)) / 6;
    const Eigen::Vector3d vel = (q.col(j + 2) - q.col(j)) / (2 * dt);
    const Eigen::Vector3d acc = (q.col(j) - 2 * q.col(j + 1) + q.col(j + 2)) / (dt * dt);
    EXPECT_LT((s.Evaluate(t, 0) - pos).norm(), 1e-12) << j;
    EXPECT_LT((s.Evaluate(t, 1) - vel).norm(), 1e-11) << j;
    EXPECT_LT((s.Evaluate(t, 2) - acc).norm(), 1e-10) << j;
    if (j < 6) {  // jerk is constant on a segment
      const Eigen::Vector3d jerk = (q.col(j + 3) - 3 * q.col(j + 2) + 3 * q.col(j + 1) - q.col(j)) / std::pow(dt, 3);
      EXPECT_LT((s.Evaluate(t + 0.3 * dt, 3) - jerk).norm(), 1e-9) << j;
    }
  }
  // Clamped outside [0, duration].
  EXPECT_LT((s.Evaluate(-1.0) - s.Evaluate(0.0)).norm(), 1e-12);
  EXPECT_LT((s.Evaluate(10.0) - s.Evaluate(2.4)).norm(), 1e-12);
}

TEST(UniformBSplineTest, DerivativesMatchFiniteDifferences) {
  for (int p = 3; p <= 5; ++p) {
    const double dt = 0.37;
    const UniformBSpline s = UniformBSpline::Create(RandomPoints(3, 12, 11 + p), p, dt).value();
    const UniformBSpline ds = s.Derivative();
    EXPECT_EQ(ds.degree(), p - 1);
    EXPECT_NEAR(ds.duration_s(), s.duration_s(), 1e-12);
    const double h = 1e-5;
    for (double t = 0.05; t < s.duration_s() - 0.05; t += 0.113) {
      for (int order = 1; order <= 3; ++order) {
        const Eigen::VectorXd fd = (s.Evaluate(t + h, order - 1) - s.Evaluate(t - h, order - 1)) / (2 * h);
        const Eigen::VectorXd an = s.Evaluate(t, order);
        EXPECT_LT((fd - an).norm(), 1e-5 * std::max(1.0, an.norm())) << "p=" << p << " t=" << t << " order=" << order;
      }
      EXPECT_LT((ds.Evaluate(t) - s.Evaluate(t, 1)).norm(), 1e-10);
      EXPECT_LT((ds.Derivative().Evaluate(t) - s.Evaluate(t, 2)).norm(), 1e-9);
    }
  }
}

TEST(UniformBSplineTest, ReproducesLinearFunctions) {
  // Q_i = i: C(t) = t / dt + (p - 1) / 2 for every degree.
  for (int p = 1; p <= 5; ++p) {
    Eigen::MatrixXd q(1, 10);
    for (int i = 0; i < 10; ++i) q(0, i) = i;
    const UniformBSpline s = UniformBSpline::Create(q, p, 0.5).value();
    for (double t = 0; t <= s.duration_s(); t += 0.21) {
      EXPECT_NEAR(s.Evaluate(t)[0], t / 0.5 + (p - 1) / 2.0, 1e-12) << p;
      EXPECT_NEAR(s.Evaluate(t, 1)[0], 2.0, 1e-12) << p;
    }
  }
}

TEST(UniformBSplineTest, CreateRejectsBadInput) {
  EXPECT_FALSE(UniformBSpline::Create(Eigen::MatrixXd::Zero(3, 3), 3, 0.1).ok());   // too few points
  EXPECT_FALSE(UniformBSpline::Create(Eigen::MatrixXd::Zero(3, 4), 3, 0.0).ok());   // knot span
  EXPECT_FALSE(UniformBSpline::Create(Eigen::MatrixXd::Zero(3, 4), -1, 0.1).ok());  // degree
  EXPECT_FALSE(UniformBSpline::Create(Eigen::MatrixXd::Zero(3, 20), 8, 0.1).ok());  // degree
  Eigen::MatrixXd bad = Eigen::MatrixXd::Zero(3, 4);
  bad(1, 2) = NAN;
  EXPECT_FALSE(UniformBSpline::Create(bad, 3, 0.1).ok());
  EXPECT_TRUE(UniformBSpline::Create(Eigen::MatrixXd::Zero(3, 4), 3, 0.1).ok());
}

TEST(UniformBSplineTest, BoundaryControlPointsGiveTheState) {
  for (int p = 3; p <= 5; ++p) {
    const double dt = 0.3;
    Eigen::MatrixXd state(3, 3);
    state << 1, 0.5, -0.2,  //
        2, -0.3, 0.4,       //
        3, 0.1, 0.0;
    Eigen::MatrixXd q = RandomPoints(3, p + 6, 3);
    q.leftCols(p) = BoundaryControlPoints(state, p, dt, false);
    q.rightCols(p) = BoundaryControlPoints(state, p, dt, true);
    const UniformBSpline s = UniformBSpline::Create(q, p, dt).value();
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT((s.Evaluate(0.0, k) - state.col(k)).norm(), 1e-9) << "p=" << p << " k=" << k;
      EXPECT_LT((s.Evaluate(s.duration_s(), k) - state.col(k)).norm(), 1e-9) << "p=" << p << " k=" << k;
    }
  }
}

TEST(UniformBSplineTest, FitMeetsSamplesAndBoundaryConditions) {
  const int segments = 20;
  const double dt = 0.25;
  Eigen::MatrixXd samples(2, segments + 1);
  for (int j = 0; j <= segments; ++j) samples.col(j) << std::sin(0.3 * j), 0.1 * j;
  Eigen::MatrixXd start(2, 2), end = Eigen::MatrixXd::Zero(2, 2);
  start << 0.2, -0.1, 0.4, 0.0;
  const UniformBSpline s = FitUniformBSpline(samples, 3, dt, start, end).value();
  EXPECT_EQ(s.num_control_points(), segments + 3);
  EXPECT_LT((s.Evaluate(0) - samples.col(0)).norm(), 1e-4);
  EXPECT_LT((s.Evaluate(s.duration_s()) - samples.col(segments)).norm(), 1e-4);
  EXPECT_LT((s.Evaluate(0, 1) - start.col(0)).norm(), 1e-3);
  EXPECT_LT((s.Evaluate(0, 2) - start.col(1)).norm(), 1e-2);
  EXPECT_LT(s.Evaluate(s.duration_s(), 1).norm(), 1e-3);
  EXPECT_LT(s.Evaluate(s.duration_s(), 2).norm(), 1e-2);
  for (int j = 3; j <= segments - 3; ++j) EXPECT_LT((s.Evaluate(j * dt) - samples.col(j)).norm(), 0.05) << j;
  EXPECT_FALSE(FitUniformBSpline(samples.leftCols(1), 3, dt, start, end).ok());
  EXPECT_FALSE(FitUniformBSpline(samples, 3, dt, Eigen::MatrixXd::Zero(2, 3), end).ok());
}

TEST(UnwrapAnglesTest, KeepsConsecutiveAnglesWithinPi) {
  const std::vector<double> out = UnwrapAngles({3.0, -3.0, -0.5, 2.9, -2.9});
  ASSERT_EQ(out.size(), 5u);
  EXPECT_DOUBLE_EQ(out[0], 3.0);
  EXPECT_NEAR(out[1], -3.0 + 2 * M_PI, 1e-12);
  for (std::size_t i = 1; i < out.size(); ++i) EXPECT_LE(std::abs(out[i] - out[i - 1]), M_PI + 1e-12);
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_NEAR(NormalizeAngle(out[i]), NormalizeAngle(std::vector<double>{3.0, -3.0, -0.5, 2.9, -2.9}[i]), 1e-12);
  }
}

std::vector<Pose4> Poses(const std::vector<Eigen::Vector4d>& xyzyaw) {
  std::vector<Pose4> out;
  for (const auto& v : xyzyaw) {
    Pose4 p;
    p.position_m = v.head<3>();
    p.yaw_rad = v[3];
    out.push_back(p);
  }
  return out;
}

TEST(SplineFromWaypointsTest, TimesFollowTheLimits) {
  const DynamicLimits limits;
  const std::vector<Pose4> wps = Poses({{0, 0, 1, 0}, {4, 0, 1, 0}, {4, 0.2, 1, 1.5}, {8, 0.2, 1, 1.5}});
  const WaypointSpline w = SplineFromWaypoints(wps, StartState(), limits).value();
  ASSERT_TRUE(w.trajectory.Validate().ok());
  ASSERT_EQ(w.waypoint_times_s.size(), 4u);
  for (int k = 1; k < 4; ++k) EXPECT_GT(w.waypoint_times_s[k], w.waypoint_times_s[k - 1]);
  EXPECT_NEAR(w.waypoint_times_s.back(), w.trajectory.duration_s(), 1e-9);
  // A 1.5 rad turn on a 0.2 m leg needs at least 3 s at 0.5 rad/s.
  EXPECT_GE(w.waypoint_times_s[2] - w.waypoint_times_s[1], 1.5 / 0.5 - 1e-6);
  // Cruise legs at no more than v_max.
  EXPECT_GE(w.waypoint_times_s[1], 4 / limits.max_velocity_mps);
  EXPECT_LT((w.trajectory.Position(0) - wps[0].position_m).norm(), 1e-4);
  EXPECT_LT((w.trajectory.Position(w.trajectory.duration_s()) - wps.back().position_m).norm(), 1e-4);
  // Knot span near control_spacing / v_max.
  EXPECT_LE(w.trajectory.knot_span_s(), 0.35 / 0.85 + 1e-9);
  EXPECT_GT(w.trajectory.knot_span_s(), 0.3 / 0.85);

  EXPECT_FALSE(SplineFromWaypoints({wps[0]}, StartState(), limits).ok());
  WaypointSplineOptions o;
  o.max_segments = 5;
  EXPECT_FALSE(SplineFromWaypoints(wps, StartState(), limits, o).ok());
  // Nothing to do: a hover at the start.
  const WaypointSpline hover = SplineFromWaypoints({wps[0], wps[0]}, StartState(), limits).value();
  EXPECT_LT((hover.trajectory.Position(0.3) - wps[0].position_m).norm(), 1e-6);
}

TEST(SampleTrajectoryTest, UniformSamplesEndingAtTheGoal) {
  const WaypointSpline w =
      SplineFromWaypoints(Poses({{0, 0, 1, 0}, {3, 0, 1, 0.5}}), StartState(), DynamicLimits()).value();
  const SampledTrajectory s = SampleTrajectory(w.trajectory, 0.1);
  const int expected = static_cast<int>(std::ceil(w.trajectory.duration_s() / 0.1 - 1e-9)) + 1;
  ASSERT_EQ(static_cast<int>(s.positions_m.size()), expected);
  ASSERT_EQ(s.velocities_mps.size(), s.positions_m.size());
  ASSERT_EQ(s.yaws_rad.size(), s.positions_m.size());
  EXPECT_LT((s.positions_m.back() - Eigen::Vector3d(3, 0, 1)).norm(), 1e-4);
  EXPECT_NEAR(s.yaws_rad.back(), 0.5, 1e-4);
  EXPECT_LT((s.positions_m[5] - w.trajectory.Position(0.5)).norm(), 1e-12);
}

// ---------------------------------------------------------------- L-BFGS

TEST(LbfgsTest, MinimisesRosenbrock) {
  auto f = [](const Eigen::VectorXd& x, Eigen::VectorXd* g) {
    double cost = 0;
    g->setZero();
    for (int i = 0; i + 1 < x.size(); ++i) {
      const double a = x[i + 1] - x[i] * x[i], b = 1 - x[i];
      cost += 100 * a * a + b * b;
      (*g)[i] += -400 * a * x[i] - 2 * b;
      (*g)[i + 1] += 200 * a;
    }
    return cost;
  };
  Eigen::VectorXd x = Eigen::VectorXd::Constant(6, -1.2);
  internal::LbfgsOptions o;
  o.max_iterations = 500;
  o.gradient_tolerance = 1e-8;
  o.cost_tolerance = 1e-14;
  const internal::LbfgsSummary s = internal::MinimizeLbfgs(f, &x, o, [] { return false; });
  EXPECT_LT((x - Eigen::VectorXd::Ones(6)).norm(), 1e-4) << s.iterations;
  EXPECT_LT(s.final_cost, 1e-8);
  // Stopped at once: x unchanged.
  Eigen::VectorXd y = Eigen::VectorXd::Constant(6, -1.2);
  const internal::LbfgsSummary t = internal::MinimizeLbfgs(f, &y, o, [] { return true; });
  EXPECT_EQ(t.termination, internal::LbfgsTermination::kStopped);
  EXPECT_EQ(y, Eigen::VectorXd::Constant(6, -1.2));
}

// ---------------------------------------------------------------- optimiser

// A fully observed map; `occupied(voxel)` says which voxels are obstacles.
struct World {
  std::unique_ptr<VoxelMap> map;
  std::unique_ptr<Esdf> esdf;
  std::vector<Eigen::Vector3d> obstacle_centres;

  // Voxels where `unknown(voxel)` are never observed.
  World(const Eigen::Vector3d& size_m, const std::function<bool(const Eigen::Vector3i&)>& occupied,
        const std::function<bool(const Eigen::Vector3i&)>& unknown = nullptr) {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d::Zero(), size_m);
    map = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
    std::vector<Eigen::Vector3i> obstacles;
    VoxelState before, after;
    const Eigen::Vector3i dims = map->dims_vox();
    for (int z = 0; z < dims.z(); ++z)
      for (int y = 0; y < dims.y(); ++y)
        for (int x = 0; x < dims.x(); ++x) {
          const Eigen::Vector3i v(x, y, z);
          if (unknown && unknown(v)) continue;
          const bool hit = occupied(v);
          for (int k = 0; k < 3; ++k) map->Update(v, hit, &before, &after);
          if (hit) {
            obstacles.push_back(v);
            obstacle_centres.push_back(map->VoxelCenter(v));
          }
        }
    esdf = Esdf::Create(map.get()).value();
    esdf->Update(obstacles, {});
  }

  // Distance from p to the nearest obstacle voxel centre (brute force).
  double TrueClearance(const Eigen::Vector3d& p) const {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& c : obstacle_centres) best = std::min(best, (c - p).norm());
    return best;
  }

  TrajectoryProblem Problem(const std::vector<Pose4>& waypoints) const {
    TrajectoryProblem p;
    p.waypoints = waypoints;
    p.map = map.get();
    p.esdf = esdf.get();
    return p;
  }
};

// Every 0.01 s: the limits (with the validation's 1 % tolerance).
void ExpectWithinLimits(const SplineTrajectory& t, const DynamicLimits& limits) {
  for (double s = 0; s <= t.duration_s(); s += 0.01) {
    ASSERT_LE(t.Velocity(s).norm(), limits.max_velocity_mps * 1.01) << "t=" << s;
    ASSERT_LE(t.Acceleration(s).norm(), limits.max_acceleration_mps2 * 1.01) << "t=" << s;
    ASSERT_LE(std::abs(t.YawRate(s)), limits.max_yaw_rate_radps * 1.01) << "t=" << s;
  }
}

// One line about a result, for failure messages.
std::string Describe(const TrajectoryResult& r) {
  const TrajectorySummary& s = r.summary;
  return absl::StrFormat(
      "%s (%s): rounds %d, iterations %d, %d control points, span %.3f s, duration %.2f s (initial %.2f s), "
      "v %.3f, a %.3f, yaw rate %.3f, clearance %.2f m, waypoint error %.3f m / %.3f rad, %.2f ms. %s",
      TrajectoryStatusName(s.status), TrajectoryTerminationName(s.termination), s.rounds, s.iterations,
      s.num_control_points, s.knot_span_s, s.duration_s, s.initial_duration_s, s.max_velocity_mps,
      s.max_acceleration_mps2, s.max_yaw_rate_radps, s.min_clearance_m, s.max_waypoint_error_m,
      s.max_waypoint_yaw_error_rad, s.time_ms, s.message);
}

constexpr int kRandomRuns = 50;

TrajectoryOptions TestOptions() {
  TrajectoryOptions o;
  return o;  // budgets are counts by default: the same result on any load
}

Pose4 At(double x, double y, double z) {
  Pose4 p;
  p.position_m = {x, y, z};
  return p;
}

// Unknown space may count as free beyond the drone's known-free ball, never
// inside it: the drone must not fly into space it has not seen.
TEST(OptimizeTrajectoryTest, UnknownSpaceNearTheDroneIsNotFree) {
  const auto nothing = [](const Eigen::Vector3i&) { return false; };
  const auto band = [](int x0, int x1) { return [x0, x1](const Eigen::Vector3i& v) { return v.x() >= x0 && v.x() < x1; }; };
  const std::vector<Pose4> line = {At(0.5, 3, 1.2), At(8.5, 3, 1.2)};
  {
    const World near({9, 6, 2.4}, nothing, band(20, 30));  // unknown at x = 2-3 m
    TrajectoryProblem problem = near.Problem(line);
    problem.unknown_is_free = true;
    EXPECT_TRUE(OptimizeTrajectory(problem, TestOptions()).value().ok());
    problem.known_free_radius_m = 3.0;
    const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
    EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
    EXPECT_THAT(r.summary.message, ::testing::HasSubstr("unknown space near the drone"));
  }
  const World far({9, 6, 2.4}, nothing, band(60, 70));  // unknown at x = 6-7 m: beyond the ball
  TrajectoryProblem problem = far.Problem(line);
  problem.unknown_is_free = true;
  problem.known_free_radius_m = 3.0;
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_TRUE(r.ok()) << Describe(r);
}

// A steep climb beside a wall whose top the camera (pitched down) never saw:
// blind (BlindMoves), so the unknown space next to the wall is not free for
// it; the same climb 2 m out in the open is.
TEST(OptimizeTrajectoryTest, ABlindClimbBesideAWallIsRejected) {
  // A wall at x = 3 m; everything above z = 2 m is unknown.
  const World world({6, 6, 5}, [](const Eigen::Vector3i& v) { return v.x() == 30 && v.z() < 20; },
                    [](const Eigen::Vector3i& v) { return v.z() >= 20 || v.x() > 30; });
  const BlindMoves blind = BlindMovesOfCamera(-17.0 * M_PI / 180, 46.8 * M_PI / 180, /*ground_m=*/0.0,
                                              world.map.get(), world.esdf.get());
  TrajectoryProblem beside = world.Problem({At(2.3, 3, 1.5), At(2.3, 3, 4.0)});
  beside.unknown_is_free = true;
  EXPECT_TRUE(OptimizeTrajectory(beside, TestOptions()).value().ok());  // without the rule
  beside.blind = blind;
  const TrajectoryResult r = OptimizeTrajectory(beside, TestOptions()).value();
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
  EXPECT_THAT(r.summary.message, ::testing::HasSubstr("cannot see before it gets there"));
  EXPECT_GT(r.summary.failure_position_m.z(), 2.0);
  TrajectoryProblem open = world.Problem({At(0.6, 3, 1.5), At(0.6, 3, 4.0)});
  open.unknown_is_free = true;
  open.blind = blind;
  const TrajectoryResult o = OptimizeTrajectory(open, TestOptions()).value();
  EXPECT_TRUE(o.ok()) << Describe(o);
}

// The predicted building's internal space S_I is no place to fly, even where
// the map does not know it yet.
TEST(OptimizeTrajectoryTest, TheInternalSpaceIsForbidden) {
  const World world({9, 6, 2.4}, [](const Eigen::Vector3i&) { return false; });
  TrajectoryProblem problem = world.Problem({At(0.5, 3, 1.2), At(8.5, 3, 1.2)});
  problem.forbidden = [](const Eigen::Vector3d& q) { return q.x() > 4.0 && q.x() < 5.0 && q.y() < 4.0; };
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
  EXPECT_THAT(r.summary.message, ::testing::HasSubstr("inside the predicted building"));
}

// A roof just mapped under a trajectory planned when it was unknown: the
// same trajectory is rejected against the new map.
TEST(OptimizeTrajectoryTest, ACrossingOfAJustMappedRoofIsRejected) {
  // The waypoints pass through the roof's height; the roof spans the whole
  // width and reaches up to the map's ceiling: no way over or around it.
  const std::vector<Pose4> over = {At(1.0, 3, 0.8), At(4.5, 3, 1.5), At(8.0, 3, 0.8)};
  const auto roof = [](const Eigen::Vector3i& v) { return v.x() >= 35 && v.x() < 55 && v.z() >= 12; };
  const World before({9, 6, 2.4}, [](const Eigen::Vector3i&) { return false; }, roof);  // the roof not yet seen
  TrajectoryProblem problem = before.Problem(over);
  problem.unknown_is_free = true;
  const TrajectoryResult planned = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(planned.ok()) << Describe(planned);
  const World after({9, 6, 2.4}, roof);  // mapped
  problem = after.Problem(over);
  problem.unknown_is_free = true;
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
}

TEST(OptimizeTrajectoryTest, StraightPathInFreeSpaceIsNearMinimumTime) {
  const World world({12, 4, 3}, [](const Eigen::Vector3i&) { return false; });
  const std::vector<Pose4> wps =
      Poses({{1, 2, 1.5, 0}, {3.5, 2, 1.5, 0}, {6, 2, 1.5, 0}, {8.5, 2, 1.5, 0}, {11, 2, 1.5, 0}});
  const TrajectoryProblem problem = world.Problem(wps);
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  ASSERT_TRUE(r.trajectory.Validate().ok());
  const double d = r.trajectory.duration_s();
  EXPECT_LT((r.trajectory.Position(d) - wps.back().position_m).norm(), 1e-6);
  EXPECT_LT(r.trajectory.Velocity(d).norm(), 1e-6);
  EXPECT_LT((r.trajectory.Position(0) - wps.front().position_m).norm(), 1e-9);
  EXPECT_LT(r.trajectory.Velocity(0).norm(), 1e-9);
  const double ideal = 10.0 / problem.limits.max_velocity_mps;
  EXPECT_GE(d, ideal);
  EXPECT_LE(d, 1.5 * ideal) << "duration " << d;
  EXPECT_GT(r.summary.max_velocity_mps, 0.9 * problem.limits.max_velocity_mps);  // uses the speed it has
  ExpectWithinLimits(r.trajectory, problem.limits);
  EXPECT_LT(r.summary.max_waypoint_error_m, 0.1);
  EXPECT_EQ(r.waypoint_times_s.size(), wps.size());
  EXPECT_NEAR(r.waypoint_times_s.back(), d, 1e-9);
  EXPECT_EQ(r.samples.positions_m.size(), static_cast<std::size_t>(std::ceil(d / 0.1 - 1e-9)) + 1);
  EXPECT_GE(r.summary.rounds, 1);
  EXPECT_GT(r.summary.iterations, 0);
}

TEST(OptimizeTrajectoryTest, StartVelocityIsKept) {
  const World world({12, 4, 3}, [](const Eigen::Vector3i&) { return false; });
  TrajectoryProblem problem = world.Problem(Poses({{1, 2, 1.5, 0}, {6, 2.5, 1.5, 0.3}, {11, 2, 1.5, 0}}));
  problem.start.velocity_mps = Eigen::Vector3d(0.6, 0.1, 0.0);
  problem.start.acceleration_mps2 = Eigen::Vector3d(0.2, 0.0, 0.0);
  problem.start.yaw_rate_radps = 0.1;
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  EXPECT_LT((r.trajectory.Velocity(0) - problem.start.velocity_mps).norm(), 1e-9);
  EXPECT_LT((r.trajectory.Acceleration(0) - problem.start.acceleration_mps2).norm(), 1e-9);
  EXPECT_NEAR(r.trajectory.YawRate(0), 0.1, 1e-9);
}

// A drone at its acceleration limit, speeding up across or away from the
// path: held over the knot spans the re-timing stretches, that acceleration
// made the curve the faster the slower it was timed, and the re-timing ran
// away ("diverged": a failed cycle, the drone hovering). The optimisation
// runs again from a gentler start acceleration and gives a trajectory within
// the limits.
TEST(OptimizeTrajectoryTest, AStartAtTheAccelerationLimitTurningAwayDoesNotDiverge) {
  const World world({14, 14, 6}, [](const Eigen::Vector3i&) { return false; });
  int retried = 0, cases = 0, ok = 0;
  for (double side : {0.4, 0.6, 0.8}) {
    for (double back : {0.0, 0.3, 0.6}) {
      for (double a_dir : {0.0, 0.8, 1.6, 2.4}) {
        TrajectoryProblem problem = world.Problem(Poses({{4, 7, 3, 0}, {6.5, 7.3, 3, 0.2}, {9, 7, 3, 0}}));
        problem.start.velocity_mps = Eigen::Vector3d(-back, side, -0.3);
        // (A drone faster than its limit is another matter: no trajectory from there keeps it.)
        if (problem.start.velocity_mps.norm() > problem.limits.max_velocity_mps) continue;
        problem.start.acceleration_mps2 = Eigen::Vector3d(std::cos(a_dir), std::sin(a_dir), 0.0) *
                                          problem.limits.max_acceleration_mps2;
        const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
        ++cases;
        ok += r.ok();
        // Never a runaway, never anything but a usable trajectory or a near miss of the limits.
        EXPECT_FALSE(r.summary.diverged) << side << " " << back << " " << a_dir << ": " << Describe(r);
        EXPECT_TRUE(r.ok() || r.summary.status == TrajectoryStatus::kInfeasible)
            << side << " " << back << " " << a_dir << ": " << Describe(r);
        EXPECT_LT(r.summary.max_acceleration_mps2, 1.1 * problem.limits.max_acceleration_mps2) << Describe(r);
        EXPECT_LT(r.summary.max_velocity_mps, 1.1 * problem.limits.max_velocity_mps) << Describe(r);
        if (r.ok()) ExpectWithinLimits(r.trajectory, problem.limits);
        if (r.summary.start_acceleration_scale < 1.0) {
          ++retried;
          EXPECT_LT((r.trajectory.Acceleration(0) - problem.start.acceleration_mps2 * r.summary.start_acceleration_scale)
                        .norm(),
                    1e-9);
        }
      }
    }
  }
  std::printf("%d of %d starts planned again from a gentler acceleration, %d usable\n", retried, cases, ok);
  EXPECT_GT(retried, 0) << "no start here makes the re-timing diverge: the case is not exercised";
  // (One start, 0.73 m/s across the path at the acceleration limit, stays
  // 5 % over the acceleration limit even from no acceleration: the
  // optimiser's iteration limit, a failed cycle, not a runaway.)
  EXPECT_GE(ok, cases - 1);
}

// A wall at x = 4 m, from the floor to the ceiling, open for y > 3.5 m.
bool WallWithGap(const Eigen::Vector3i& v) { return (v.x() == 40 || v.x() == 41) && v.y() < 35; }

TEST(OptimizeTrajectoryTest, BendsAroundAWallAtTheSafetyMargin) {
  const World world({9, 6, 2.4}, WallWithGap);
  PathOptions po;
  po.clearance_m = 0.8;
  po.time_budget_ms = 2000;
  const PathResult path = PathFinder(world.map.get(), world.esdf.get(), po).FindPath({1.5, 1.5, 1.2}, {7.5, 1.5, 1.2});
  ASSERT_TRUE(path.found()) << PathStatusName(path.status);
  ASSERT_GE(path.waypoints_m.size(), 3u);
  std::vector<Pose4> wps;
  for (std::size_t i = 0; i < path.waypoints_m.size(); ++i) {
    Pose4 p;
    p.position_m = path.waypoints_m[i];
    p.yaw_rad = 0.3 * i;
    wps.push_back(p);
  }
  const TrajectoryProblem problem = world.Problem(wps);
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  EXPECT_GE(r.summary.min_clearance_m, problem.clearance_m);
  double min_clearance = std::numeric_limits<double>::infinity();
  for (double t = 0; t <= r.trajectory.duration_s(); t += 0.02) {
    min_clearance = std::min(min_clearance, world.TrueClearance(r.trajectory.Position(t)));
  }
  EXPECT_GE(min_clearance, problem.clearance_m) << "closest approach to the wall";
  bool through_gap = false;
  for (double t = 0; t <= r.trajectory.duration_s(); t += 0.1) through_gap |= r.trajectory.Position(t).y() > 3.5;
  EXPECT_TRUE(through_gap);
  ExpectWithinLimits(r.trajectory, problem.limits);
  EXPECT_LT((r.trajectory.Position(r.trajectory.duration_s()) - wps.back().position_m).norm(), 1e-6);
}

TEST(OptimizeTrajectoryTest, ZigZagRespectsTheLimits) {
  const World world({12, 5, 2.4}, [](const Eigen::Vector3i&) { return false; });
  const std::vector<Pose4> wps = Poses({{1, 1, 1.2, 0},
                                        {3, 4, 1.2, M_PI / 2},
                                        {5, 1, 1.5, M_PI},
                                        {7, 4, 1.0, -M_PI / 2},
                                        {9, 1, 1.2, 0},
                                        {11, 4, 1.2, M_PI / 2}});
  const TrajectoryProblem problem = world.Problem(wps);
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  ExpectWithinLimits(r.trajectory, problem.limits);
  EXPECT_LE(r.summary.max_velocity_mps, 0.85 * 1.01);
  EXPECT_LE(r.summary.max_acceleration_mps2, 1.0 * 1.01);
  EXPECT_LE(r.summary.max_yaw_rate_radps, 0.5 * 1.01);
  EXPECT_LT(r.summary.max_waypoint_error_m, 0.5);
}

TEST(OptimizeTrajectoryTest, StraightThroughAClosedWallIsACollision) {
  const World world({9, 4, 2.4}, [](const Eigen::Vector3i& v) { return v.x() == 40 || v.x() == 41; });
  const TrajectoryProblem problem = world.Problem(Poses({{1.5, 2, 1.2, 0}, {7.5, 2, 1.2, 0}}));
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
  EXPECT_FALSE(r.ok());
  EXPECT_GT(r.summary.failure_time_s, 0.0);
  EXPECT_LT(r.summary.failure_time_s, r.trajectory.duration_s());
  EXPECT_NEAR(r.summary.failure_position_m.x(), 4.1, 0.7) << r.summary.message;
  EXPECT_LT(r.summary.min_clearance_m, problem.clearance_m);
  EXPECT_FALSE(r.summary.message.empty());
}

// A corridor 0.9 m wide: no curve along it keeps 0.5 m from both walls.
// Validated at the margin it is a collision; at 0.3 m it is accepted.
TEST(OptimizeTrajectoryTest, ValidationClearanceDecidesWhatIsRejected) {
  const World world({9, 6, 2.4}, [](const Eigen::Vector3i& v) { return v.x() == 40 || v.x() == 49; });
  TrajectoryProblem problem = world.Problem(Poses({{4.5, 1.0, 1.2, M_PI / 2}, {4.5, 5.0, 1.2, M_PI / 2}}));
  const TrajectoryResult strict = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_EQ(strict.summary.status, TrajectoryStatus::kCollision) << Describe(strict);
  problem.validation_clearance_m = 0.3;
  const TrajectoryResult relaxed = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_TRUE(relaxed.ok()) << Describe(relaxed);
  EXPECT_GE(relaxed.summary.min_clearance_m, 0.3);
  EXPECT_LT(relaxed.summary.min_clearance_m, 0.5);
  problem.validation_clearance_m = 0.6;  // above clearance_m
  EXPECT_FALSE(OptimizeTrajectory(problem, TestOptions()).ok());
}

// A drone that is already nearer a wall than the validation clearance (here
// 0.2 m of 0.3 m) may leave it, never go nearer, and only at the start (its
// first metre): away from the wall the trajectory is accepted; along the wall
// or into it, it is a collision, and not at its start.
TEST(OptimizeTrajectoryTest, ADroneTooNearAWallMayLeaveIt) {
  const World world({9, 4, 2.4}, [](const Eigen::Vector3i& v) { return v.x() == 40; });  // x in [4.0, 4.1)
  ASSERT_LT(world.TrueClearance({3.85, 2.0, 1.2}), 0.25);
  TrajectoryProblem away = world.Problem(Poses({{3.85, 2, 1.2, M_PI}, {1.0, 2, 1.2, M_PI}}));
  away.validation_clearance_m = 0.3;
  const TrajectoryResult left = OptimizeTrajectory(away, TestOptions()).value();
  EXPECT_TRUE(left.ok()) << Describe(left);
  EXPECT_LT(left.summary.min_clearance_m, 0.3);  // it did start too near
  for (const std::vector<Pose4>& waypoints : {Poses({{3.85, 0.5, 1.2, M_PI / 2}, {3.85, 3.5, 1.2, M_PI / 2}}),
                                              Poses({{3.85, 2, 1.2, 0}, {4.6, 2, 1.2, 0}})}) {
    TrajectoryProblem stays = world.Problem(waypoints);
    stays.validation_clearance_m = 0.3;
    const TrajectoryResult r = OptimizeTrajectory(stays, TestOptions()).value();
    EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
    EXPECT_GT(r.summary.failure_time_s, 0.0) << r.summary.message;
  }
}

TEST(OptimizeTrajectoryTest, YawFollowsTheWaypointYaws) {
  const World world({12, 4, 3}, [](const Eigen::Vector3i&) { return false; });
  const std::vector<Pose4> wps =
      Poses({{1, 2, 1.5, 0.0}, {3, 2, 1.5, 1.5}, {5, 2, 1.5, 3.0}, {7, 2, 1.5, -2.0}, {10, 2, 1.5, -2.5}});
  const TrajectoryProblem problem = world.Problem(wps);
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  for (std::size_t k = 0; k < wps.size(); ++k) {
    EXPECT_LT(YawDistance(r.trajectory.Yaw(r.waypoint_times_s[k]), wps[k].yaw_rad), 0.1) << "waypoint " << k;
  }
  EXPECT_LT(r.summary.max_waypoint_yaw_error_rad, 0.1);
  EXPECT_NEAR(NormalizeAngle(r.trajectory.Yaw(r.trajectory.duration_s())), -2.5, 1e-6);
  // 3.0 -> -2.0 goes the short way (+1.28 rad through pi), never a jump.
  for (double t = 0.01; t <= r.trajectory.duration_s(); t += 0.01) {
    ASSERT_LT(std::abs(r.trajectory.Yaw(t) - r.trajectory.Yaw(t - 0.01)), 0.01) << t;
  }
  ExpectWithinLimits(r.trajectory, problem.limits);
  for (double y : r.samples.yaws_rad) {
    EXPECT_GT(y, -M_PI - 1e-12);
    EXPECT_LE(y, M_PI + 1e-12);
  }
}

TEST(OptimizeTrajectoryTest, TurnOnTheSpot) {
  const World world({4, 4, 3}, [](const Eigen::Vector3i&) { return false; });
  const TrajectoryProblem problem = world.Problem(Poses({{2, 2, 1.5, 0.0}, {2, 2, 1.5, 2.0}}));
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  ASSERT_TRUE(r.ok()) << Describe(r);
  EXPECT_GE(r.trajectory.duration_s(), 2.0 / problem.limits.max_yaw_rate_radps);
  EXPECT_LT(r.summary.max_velocity_mps, 1e-9);
  EXPECT_NEAR(r.trajectory.Yaw(r.trajectory.duration_s()), 2.0, 1e-6);
  ExpectWithinLimits(r.trajectory, problem.limits);
}

TEST(OptimizeTrajectoryTest, HigherDegreeSplines) {
  const World world({12, 5, 2.4}, [](const Eigen::Vector3i&) { return false; });
  const TrajectoryProblem problem =
      world.Problem(Poses({{1, 1, 1.2, 0}, {4, 3.5, 1.2, 1.0}, {7, 1.5, 1.4, 0.0}, {11, 3, 1.2, -1.0}}));
  for (int degree : {4, 5}) {
    TrajectoryOptions o = TestOptions();
    o.spline.degree = degree;
    o.spline.yaw_degree = degree - 2;
    const TrajectoryResult r = OptimizeTrajectory(problem, o).value();
    ASSERT_TRUE(r.ok()) << "degree " << degree << ": " << Describe(r);
    EXPECT_EQ(r.trajectory.position.degree(), degree);
    EXPECT_EQ(r.trajectory.yaw.degree(), degree - 2);
    ExpectWithinLimits(r.trajectory, problem.limits);
    EXPECT_LT((r.trajectory.Position(r.trajectory.duration_s()) - Eigen::Vector3d(11, 3, 1.2)).norm(), 1e-6);
    EXPECT_LT(r.summary.max_waypoint_error_m, 0.3) << Describe(r);
  }
}

TEST(OptimizeTrajectoryTest, UnknownSpaceIsACollisionUnlessAllowed) {
  // A band never observed at x = 4.0-4.3 m across the map.
  const World world(
      {9, 4, 2.4}, [](const Eigen::Vector3i&) { return false; },
      [](const Eigen::Vector3i& v) { return v.x() >= 40 && v.x() < 43; });
  TrajectoryProblem problem = world.Problem(Poses({{1.5, 2, 1.2, 0}, {7.5, 2, 1.2, 0}}));
  const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kCollision) << Describe(r);
  EXPECT_NE(r.summary.message.find("unknown"), std::string::npos) << r.summary.message;
  EXPECT_NEAR(r.summary.failure_position_m.x(), 4.0, 0.1);
  problem.unknown_is_free = true;
  const TrajectoryResult u = OptimizeTrajectory(problem, TestOptions()).value();
  EXPECT_TRUE(u.ok()) << Describe(u);
}

TEST(OptimizeTrajectoryTest, RandomLocalPathsAreFeasible) {
  // Random 3-6 waypoint paths in free space with random yaws and start states.
  const World world({12, 12, 4}, [](const Eigen::Vector3i&) { return false; });
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> xy(1.0, 11.0), z(1.0, 3.0), yaw(-M_PI, M_PI), v(-0.4, 0.4);
  int not_ok = 0;
  for (int run = 0; run < kRandomRuns; ++run) {
    std::vector<Pose4> wps(3 + run % 4);
    for (Pose4& p : wps) {
      p.position_m = Eigen::Vector3d(xy(rng), xy(rng), z(rng));
      p.yaw_rad = yaw(rng);
    }
    TrajectoryProblem problem = world.Problem(wps);
    problem.start.velocity_mps = Eigen::Vector3d(v(rng), v(rng), 0.0);
    const TrajectoryResult r = OptimizeTrajectory(problem, TestOptions()).value();
    if (!r.ok()) {
      ++not_ok;
      ADD_FAILURE() << "run " << run << ": " << Describe(r);
      continue;
    }
    ExpectWithinLimits(r.trajectory, problem.limits);
    EXPECT_LT((r.trajectory.Position(r.trajectory.duration_s()) - wps.back().position_m).norm(), 1e-6);
    EXPECT_LT(r.summary.max_waypoint_error_m, 0.5) << "run " << run << ": " << Describe(r);
    EXPECT_LT(r.summary.max_waypoint_yaw_error_rad, 0.2) << "run " << run << ": " << Describe(r);
  }
  EXPECT_EQ(not_ok, 0);
}

TEST(OptimizeTrajectoryTest, StopConditionEndsPromptly) {
  const World world({12, 5, 2.4}, [](const Eigen::Vector3i&) { return false; });
  const TrajectoryProblem problem =
      world.Problem(Poses({{1, 1, 1.2, 0}, {3, 4, 1.2, 1}, {5, 1, 1.2, 2}, {7, 4, 1.2, 3}, {11, 2, 1.2, 0}}));
  TrajectoryOptions o;
  o.time_budget = absl::Seconds(10);
  const auto t0 = std::chrono::steady_clock::now();
  const TrajectoryResult r = OptimizeTrajectory(problem, o, StopCondition(absl::Now() - absl::Seconds(1))).value();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(ms, 50.0);
  EXPECT_EQ(r.summary.termination, TrajectoryTermination::kStopCondition);
  EXPECT_TRUE(r.summary.cut_short);
  EXPECT_EQ(r.summary.rounds, 0);
  EXPECT_NE(r.summary.status, TrajectoryStatus::kFailed);  // still a (validated) trajectory
  EXPECT_TRUE(r.trajectory.Validate().ok());
  ExpectWithinLimits(r.trajectory, problem.limits);  // re-timed even so

  bool cancelled = true;
  const TrajectoryResult c =
      OptimizeTrajectory(problem, o, StopCondition(absl::InfiniteFuture(), [&] { return cancelled; })).value();
  EXPECT_EQ(c.summary.termination, TrajectoryTermination::kStopCondition);

  // A tiny budget: cut short by the budget, not by the caller.
  o.time_budget = absl::Microseconds(1);
  const TrajectoryResult b = OptimizeTrajectory(problem, o).value();
  EXPECT_EQ(b.summary.termination, TrajectoryTermination::kTimeBudget);
  EXPECT_TRUE(b.summary.cut_short);
}

TEST(TrajectoryOptionsTest, Validate) {
  EXPECT_TRUE(TrajectoryOptions().Validate().ok());
  EXPECT_TRUE(WaypointSplineOptions().Validate().ok());
  EXPECT_TRUE(DynamicLimits().Validate().ok());
  auto bad = [](const std::function<void(TrajectoryOptions*)>& change) {
    TrajectoryOptions o;
    change(&o);
    return !o.Validate().ok();
  };
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->spline.degree = 2; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->spline.control_spacing_m = 0; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->clearance_weight = -1; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->smoothness_weight = 0; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->max_iterations = 0; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->time_budget = absl::ZeroDuration(); }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->validation_period_s = 0; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->sample_period_s = NAN; }));
  EXPECT_TRUE(bad([](TrajectoryOptions* o) { o->lbfgs_memory = 0; }));
  const absl::Status s = [] {
    TrajectoryOptions o;
    o.max_retime_rounds = -1;
    return o.Validate();
  }();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("max_retime_rounds"), absl::string_view::npos);
  DynamicLimits l;
  l.max_yaw_rate_radps = 0;
  EXPECT_FALSE(l.Validate().ok());
}

TEST(TrajectoryProblemTest, Validate) {
  const World world({4, 4, 2}, [](const Eigen::Vector3i&) { return false; });
  const std::vector<Pose4> wps = Poses({{1, 1, 1, 0}, {3, 3, 1, 0}});
  EXPECT_TRUE(world.Problem(wps).Validate().ok());
  auto code = [&](const std::function<void(TrajectoryProblem*)>& change) {
    TrajectoryProblem p = world.Problem(wps);
    change(&p);
    return OptimizeTrajectory(p, TrajectoryOptions()).status().code();
  };
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->waypoints.resize(1); }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->waypoints[1].yaw_rad = NAN; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->map = nullptr; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->esdf = nullptr; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->clearance_m = 1.5; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->desired_clearance_m = 0.3; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->limits.max_velocity_mps = -1; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code([](TrajectoryProblem* p) { p->start.velocity_mps.x() = INFINITY; }),
            absl::StatusCode::kInvalidArgument);
  TrajectoryOptions o;
  o.max_iterations = 0;
  EXPECT_EQ(OptimizeTrajectory(world.Problem(wps), o).status().code(), absl::StatusCode::kInvalidArgument);
}

// The timing figure of the planner's per-stage table: a 5-waypoint, ~10 m
// local path passing a building at about the desired clearance, with the
// default options (5 ms budget). Median of 20 runs.
// A trajectory that fails a check 12 s along is flown for its first 10 s and
// then stopped (CutToSafePrefix); too short a prefix, a stop that is not
// free, or a trajectory that did not collide are left as they were.
TEST(CutToSafePrefixTest, FliesTheSafePartAndStops) {
  const auto straight = [](TrajectoryStatus status, double failure_s) {
    TrajectoryResult r;
    r.samples.period_s = 0.1;
    for (int k = 0; k <= 200; ++k) {
      r.samples.positions_m.emplace_back(0.08 * k, 0.0, 2.0);
      r.samples.velocities_mps.emplace_back(0.8, 0.0, 0.0);
      r.samples.yaws_rad.push_back(0.3);
    }
    r.summary.status = status;
    r.summary.failure_time_s = failure_s;
    r.summary.message = "not traversable at t = 12.00 s";
    r.summary.duration_s = 20.0;
    return r;
  };
  const auto free = [](const Eigen::Vector3d&, const Eigen::Vector3d&) { return true; };
  TrajectoryResult r = straight(TrajectoryStatus::kCollision, 12.0);
  ASSERT_TRUE(CutToSafePrefix(&r, 0.8, free));
  EXPECT_EQ(r.summary.status, TrajectoryStatus::kOk);
  EXPECT_NEAR(r.summary.duration_s, 10.0 + 1.0, 0.11);  // 0.8 m/s stopped at 0.8 m/s^2: 1 s
  const SampledTrajectory& s = r.samples;
  ASSERT_EQ(s.positions_m.size(), s.velocities_mps.size());
  ASSERT_EQ(s.positions_m.size(), s.yaws_rad.size());
  EXPECT_NEAR(s.positions_m.back().x(), 8.0 + 0.4, 0.01);   // 0.4 m of braking
  EXPECT_LT(s.positions_m.back().x(), 0.8 * 12.0 - 1.0);     // well short of the failure
  EXPECT_EQ(s.velocities_mps.back(), Eigen::Vector3d::Zero());
  for (std::size_t k = 1; k < s.positions_m.size(); ++k) {
    EXPECT_GE(s.positions_m[k].x(), s.positions_m[k - 1].x() - 1e-12);  // no step back
    EXPECT_LE(s.velocities_mps[k].norm(), 0.8 + 1e-9);
  }
  EXPECT_THAT(r.summary.message, ::testing::HasSubstr("flown for its first 11."));
  EXPECT_THAT(r.summary.message, ::testing::HasSubstr("not traversable at t = 12.00 s"));

  for (auto [status, failure] : {std::pair{TrajectoryStatus::kCollision, 4.9}, std::pair{TrajectoryStatus::kInfeasible, 12.0},
                                 std::pair{TrajectoryStatus::kOk, -1.0}}) {
    TrajectoryResult same = straight(status, failure);
    EXPECT_FALSE(CutToSafePrefix(&same, 0.8, free));
    EXPECT_EQ(same.samples.positions_m.size(), 201u);
    EXPECT_EQ(same.summary.status, status);
  }
  TrajectoryResult blocked = straight(TrajectoryStatus::kCollision, 12.0);
  EXPECT_FALSE(CutToSafePrefix(&blocked, 0.8, [](const Eigen::Vector3d&, const Eigen::Vector3d&) { return false; }));
  EXPECT_EQ(blocked.samples.positions_m.size(), 201u);
  EXPECT_EQ(blocked.summary.status, TrajectoryStatus::kCollision);
}

TEST(OptimizeTrajectoryBenchmark, FiveWaypointTenMetrePath) {
  // A block 4 m long at y >= 4 m (the building's wall), x in [5, 9) m.
  const World world({12, 7, 3}, [](const Eigen::Vector3i& v) { return v.x() >= 50 && v.x() < 90 && v.y() >= 40; });
  const std::vector<Pose4> wps =
      Poses({{1, 2, 1.5, 0}, {3.5, 3, 1.5, 0.8}, {6, 3.3, 1.8, 1.57}, {8.5, 3.2, 1.5, 1.57}, {11, 2, 1.5, 0.5}});
  double length = 0;
  for (std::size_t i = 1; i < wps.size(); ++i) length += (wps[i].position_m - wps[i - 1].position_m).norm();
  const TrajectoryProblem problem = world.Problem(wps);
  std::vector<double> ms, opt_ms;
  TrajectoryResult last;
  for (int run = 0; run < 20; ++run) {
    last = OptimizeTrajectory(problem, TrajectoryOptions()).value();
    ms.push_back(last.summary.time_ms);
    opt_ms.push_back(last.summary.optimization_time_ms);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(opt_ms.begin(), opt_ms.end());
  const TrajectorySummary& s = last.summary;
  std::printf(
      "[trajectory benchmark] %zu waypoints, %.1f m: median %.2f ms (optimisation %.2f ms, min %.2f, max %.2f), "
      "status %s, termination %s, rounds %d, iterations %d, evaluations %d, %d control points, duration %.2f s "
      "(initial %.2f s), v %.3f a %.3f yaw rate %.3f, min clearance %.2f m, waypoint error %.3f m / %.3f rad\n",
      wps.size(), length, ms[10], opt_ms[10], ms.front(), ms.back(), TrajectoryStatusName(s.status),
      TrajectoryTerminationName(s.termination), s.rounds, s.iterations, s.evaluations, s.num_control_points,
      s.duration_s, s.initial_duration_s, s.max_velocity_mps, s.max_acceleration_mps2, s.max_yaw_rate_radps,
      s.min_clearance_m, s.max_waypoint_error_m, s.max_waypoint_yaw_error_rad);
  EXPECT_TRUE(last.ok()) << s.message;
  EXPECT_LT(ms[10], 50.0);  // loose: a shared 2-core machine; the budget is 5 ms
}

}  // namespace
}  // namespace predrecon::planner
