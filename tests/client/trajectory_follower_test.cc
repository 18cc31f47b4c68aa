// Following planned trajectories: samples and B-splines give the same reference.
#include "client/trajectory_follower.h"

#include <gtest/gtest.h>

namespace predrecon::client {
namespace {

// A uniform cubic spline whose control points lie evenly on a line moves at
// constant speed along it: C(t) = Q_0 + (t / dt + 1) * step for the knots at (k - 3) dt.
v1::Trajectory LineSpline(double start_s) {
  v1::Trajectory t;
  t.set_start_time_s(start_s);
  t.set_degree(3);
  t.set_yaw_degree(3);
  t.set_knot_span_s(0.5);
  for (int i = 0; i < 8; ++i) {
    t.add_control_points_m(0.2 * i);
    t.add_control_points_m(1.0);
    t.add_control_points_m(2.0);
    t.add_yaw_control_points_rad(0.1 * i);
  }
  return t;
}

TEST(TrajectoryFollowerTest, EvaluatesUniformBSplines) {
  auto r = TrajectoryReference::Create(LineSpline(10.0));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_DOUBLE_EQ(r->end_time_s(), 10.0 + 5 * 0.5);
  for (double tau : {0.0, 0.3, 1.0, 2.49}) {
    const ReferencePoint p = r->At(10.0 + tau);
    EXPECT_NEAR(p.position_m.x(), 0.2 * (tau / 0.5 + 1.0), 1e-9) << tau;
    EXPECT_NEAR(p.position_m.y(), 1.0, 1e-12);
    EXPECT_NEAR(p.velocity_mps.x(), 0.2 / 0.5, 1e-9);
    EXPECT_NEAR(p.yaw_rad, 0.1 * (tau / 0.5 + 1.0), 1e-9);
  }
  // At rest after the end, held at the start before it.
  EXPECT_EQ(r->At(20.0).velocity_mps.norm(), 0.0);
  EXPECT_NEAR(r->final_position_m().x(), 0.2 * 6, 1e-9);
  EXPECT_NEAR(r->At(0.0).position_m.x(), 0.2, 1e-9);
  EXPECT_NEAR(r->length_m(), 1.0, 1e-6);
}

TEST(TrajectoryFollowerTest, PrefersSamplesAndInterpolatesThem) {
  v1::Trajectory t = LineSpline(0.0);
  t.set_sample_period_s(0.1);
  for (int k = 0; k <= 25; ++k) {
    const double tau = std::min(0.1 * k, 2.5);
    t.add_sample_positions_m(0.2 * (tau / 0.5 + 1.0));
    t.add_sample_positions_m(1.0);
    t.add_sample_positions_m(2.0);
    for (double v : {0.4, 0.0, 0.0}) t.add_sample_velocities_mps(v);
    t.add_sample_yaws_rad(0.1 * (tau / 0.5 + 1.0));
  }
  t.set_duration_s(2.5);
  auto r = TrajectoryReference::Create(t);
  ASSERT_TRUE(r.ok()) << r.status();
  auto spline = TrajectoryReference::Create(LineSpline(0.0));
  for (double time : {0.05, 0.77, 1.5, 2.45}) {
    EXPECT_NEAR((r->At(time).position_m - spline->At(time).position_m).norm(), 0.0, 1e-9) << time;
    EXPECT_NEAR(r->At(time).yaw_rad, spline->At(time).yaw_rad, 1e-9);
  }
}

TEST(TrajectoryFollowerTest, RejectsBrokenTrajectories) {
  v1::Trajectory t;
  EXPECT_EQ(TrajectoryReference::Create(t).status().code(), absl::StatusCode::kInvalidArgument);
  t = LineSpline(0.0);
  t.add_control_points_m(1.0);  // not a multiple of 3
  EXPECT_EQ(TrajectoryReference::Create(t).status().code(), absl::StatusCode::kInvalidArgument);
  t = LineSpline(0.0);
  t.set_sample_period_s(0.1);
  t.add_sample_yaws_rad(0.0);  // a yaw without position and velocity
  EXPECT_EQ(TrajectoryReference::Create(t).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(TrajectoryFollowerTest, HoldStaysPut) {
  const TrajectoryReference hold = TrajectoryReference::Hold({1, 2, 3}, 0.5);
  EXPECT_TRUE(hold.is_hold());
  EXPECT_EQ(hold.At(100.0).position_m, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(hold.At(100.0).velocity_mps.norm(), 0.0);
}

}  // namespace
}  // namespace predrecon::client
