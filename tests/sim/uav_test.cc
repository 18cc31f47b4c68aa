// Tests of sim/uav.h: limits on speed, acceleration and yaw rate, reaching
// goals, following time-stamped poses, and collision reports.
#include "sim/uav.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/building_generator.h"

namespace predrecon::sim {
namespace {

UavState At(const Eigen::Vector3d& p, double yaw = 0.0) {
  UavState s;
  s.position_m = p;
  s.yaw_rad = yaw;
  return s;
}

TEST(UavTest, RespectsSpeedAccelerationAndYawRateLimits) {
  auto uav = Uav::Create(At({0, 0, 5}, 0.0));
  ASSERT_TRUE(uav.ok());
  const UavLimits limits = uav->limits();
  EXPECT_DOUBLE_EQ(limits.v_max_mps, 0.85);
  EXPECT_DOUBLE_EQ(limits.a_max_mps2, 1.0);
  EXPECT_DOUBLE_EQ(limits.yaw_rate_max_radps, 0.5);
  const double dt = 0.02;
  ReferencePoint far;
  far.position_m = {30, -20, 8};
  far.yaw_rad = 3.0;
  double max_speed = 0, max_accel = 0, max_yaw_rate = 0;
  UavState prev = uav->state();
  for (int i = 0; i < 1500; ++i) {
    ASSERT_TRUE(uav->Step(dt, far).ok());
    const UavState& s = uav->state();
    max_speed = std::max(max_speed, s.velocity_mps.norm());
    max_accel = std::max(max_accel, (s.velocity_mps - prev.velocity_mps).norm() / dt);
    max_yaw_rate = std::max(max_yaw_rate, YawDistance(s.yaw_rad, prev.yaw_rad) / dt);
    prev = s;
  }
  EXPECT_LE(max_speed, 0.85 + 1e-9);
  EXPECT_GT(max_speed, 0.84);  // it does fly at full speed
  EXPECT_LE(max_accel, 1.0 + 1e-9);
  EXPECT_GT(max_accel, 0.9);
  EXPECT_LE(max_yaw_rate, 0.5 + 1e-9);
  EXPECT_NEAR(uav->state().yaw_rad, 3.0, 1e-6);  // 3 rad at 0.5 rad/s: done after 6 s
  EXPECT_NEAR(uav->time_s(), 1500 * dt, 1e-9);
  EXPECT_EQ(uav->collision_count(), 0);  // no world: no checks
}

TEST(UavTest, FlyToArrivesWithoutOvershootAndTimesOut) {
  auto uav = Uav::Create(At({0, 0, 5}));
  ASSERT_TRUE(uav.ok());
  const Pose4 goal{{4, 3, 6}, -2.0};
  ASSERT_TRUE(uav->FlyTo(goal, 60.0).ok());
  EXPECT_LT((uav->state().position_m - goal.position_m).norm(), 0.05);
  EXPECT_LT(YawDistance(uav->state().yaw_rad, goal.yaw_rad), 0.02);
  // 5.1 m at 0.85 m/s with 1 m/s^2 ramps needs at least 6.8 s.
  EXPECT_GT(uav->time_s(), 6.8);
  EXPECT_LT(uav->time_s(), 12.0);
  const auto s = uav->FlyTo({{100, 0, 5}, 0.0}, 5.0);
  EXPECT_EQ(s.code(), absl::StatusCode::kDeadlineExceeded);
}

TEST(UavTest, FollowsTimeStampedPoses) {
  auto ref = MakeReference({{0.0, {{0, 0, 5}, 0.0}}, {10.0, {{5, 0, 5}, 1.0}}, {20.0, {{5, 5, 5}, -3.0}}});
  ASSERT_TRUE(ref.ok());
  EXPECT_TRUE((*ref)(5.0).position_m.isApprox(Eigen::Vector3d(2.5, 0, 5)));
  EXPECT_TRUE((*ref)(5.0).velocity_mps.isApprox(Eigen::Vector3d(0.5, 0, 0)));
  EXPECT_NEAR((*ref)(15.0).yaw_rad, NormalizeAngle(1.0 + 0.5 * NormalizeAngle(-3.0 - 1.0)), 1e-12);
  EXPECT_TRUE((*ref)(99.0).position_m.isApprox(Eigen::Vector3d(5, 5, 5)));
  auto uav = Uav::Create(At({0, 0, 5}));
  ASSERT_TRUE(uav->Follow(*ref, 10.0).ok());
  // 0.5 m/s is under v_max: the drone tracks closely.
  EXPECT_LT((uav->state().position_m - Eigen::Vector3d(5, 0, 5)).norm(), 0.3);
  ASSERT_TRUE(uav->Follow(*ref, 15.0).ok());
  EXPECT_LT((uav->state().position_m - Eigen::Vector3d(5, 5, 5)).norm(), 0.05);
  EXPECT_NEAR(uav->time_s(), 25.0, 1e-9);

  EXPECT_FALSE(MakeReference({}).ok());
  EXPECT_FALSE(MakeReference({{1.0, {}}, {1.0, {}}}).ok());
}

TEST(UavTest, DetectsCollisionWithAWall) {
  auto scene = BuiltInScene("box_house");
  ASSERT_TRUE(scene.ok());
  auto world = Renderer::Create(*scene);
  ASSERT_TRUE(world.ok());
  const double front_y = scene->target_bounds.min().y();
  // 3 m in front of the house at 2.5 m, flying straight through it.
  auto uav = Uav::Create(At({0.3, front_y - 3.0, 2.5}, M_PI / 2), UavLimits(), &*world);
  ASSERT_TRUE(uav.ok());
  // The model has no contact physics: it flies on through the house and
  // reports the collision instead of stopping silently.
  ASSERT_TRUE(uav->FlyTo({{0.3, front_y + 2.0, 2.5}, M_PI / 2}, 30.0).ok());
  ASSERT_GE(uav->collision_count(), 1);
  EXPECT_LE(uav->collision_count(), 3);  // one per entry into contact, not one per step
  const Collision& c = uav->collisions().front();
  EXPECT_FALSE(c.is_ground);
  EXPECT_TRUE(c.surface_normal.isApprox(Eigen::Vector3d(0, -1, 0), 1e-6));
  // Reported when the body sphere (0.2 m) reaches the facade (walls, frames, sills stand out < 0.2 m).
  EXPECT_GT(c.position_m.y(), front_y - 0.2 - 0.2 - 0.02);
  EXPECT_LT(c.position_m.y(), front_y);
  EXPECT_GT(c.time_s, 2.0);

  // A flight that keeps its distance reports nothing.
  auto safe = Uav::Create(At({0.3, front_y - 3.0, 2.5}), UavLimits(), &*world);
  ASSERT_TRUE(safe->FlyTo({{0.3, front_y - 1.0, 2.5}, 0.0}, 30.0).ok());
  EXPECT_EQ(safe->collision_count(), 0);
  EXPECT_FALSE(safe->in_collision());
}

TEST(UavTest, RejectsBadInput) {
  UavLimits limits;
  limits.v_max_mps = 0;
  EXPECT_EQ(Uav::Create(UavState(), limits).status().code(), absl::StatusCode::kInvalidArgument);
  auto uav = Uav::Create(UavState());
  EXPECT_FALSE(uav->Step(0.0, ReferencePoint()).ok());
  ReferencePoint nan;
  nan.position_m.x() = std::nan("");
  EXPECT_FALSE(uav->Step(0.02, nan).ok());
}

}  // namespace
}  // namespace predrecon::sim
