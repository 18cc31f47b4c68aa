#include "client/safety_monitor.h"

#include <cmath>

#include <gtest/gtest.h>

namespace predrecon::client {
namespace {

class SafetyMonitorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(-2, -2, 0), Eigen::Vector3d(8, 2, 3));
    auto map = VoxelMap::Create(o);
    ASSERT_TRUE(map.ok()) << map.status();
    map_ = std::make_unique<VoxelMap>(std::move(*map));
  }
  // A wall across x = 5 m (one voxel thick), as a depth frame would map it.
  void MapWall() {
    const Eigen::Vector3i lo = map_->VoxelIndex(Eigen::Vector3d(5.0, -1.5, 0.0));
    const Eigen::Vector3i hi = map_->VoxelIndex(Eigen::Vector3d(5.0, 1.5, 2.9));
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y) {
        VoxelState before, after = VoxelState::kUnknown;
        for (int k = 0; k < 10 && after != VoxelState::kOccupied; ++k) map_->Update({lo.x(), y, z}, true, &before, &after);
      }
  }
  std::unique_ptr<VoxelMap> map_;
};

// 0.8 m/s along +x at 1.5 m height, from x = 0 at t = 10 s.
Eigen::Vector3d Straight(double t) { return {0.8 * (t - 10.0), 0.0, 1.5}; }

TEST_F(SafetyMonitorTest, ATrajectoryIntoAJustMappedWallIsUnsafeBeforeIt) {
  SafetyCheckOptions o;
  o.horizon_s = 10.0;
  EXPECT_FALSE(FirstHazard(*map_, Straight, 10.0, 20.0, o)) << "nothing mapped yet";
  MapWall();
  const auto hazard = FirstHazard(*map_, Straight, 10.0, 20.0, o);
  ASSERT_TRUE(hazard);
  // The wall's nearest voxel centres are at x = 5.05, y = +-0.05, z = 1.5 +- 0.05:
  // the first unsafe sample is the first within 0.28 m of one, and the one
  // a step before it is not.
  EXPECT_NEAR(hazard->obstacle_m.x(), 5.05, 1e-6);
  const auto wall_distance = [](double x) { return std::sqrt((5.05 - x) * (5.05 - x) + 2 * 0.05 * 0.05); };
  EXPECT_LT(wall_distance(hazard->position_m.x()), o.clearance_m);
  EXPECT_NEAR((hazard->position_m - hazard->obstacle_m).norm(), wall_distance(hazard->position_m.x()), 1e-9);
  EXPECT_GE(wall_distance(hazard->position_m.x() - 0.8 * o.step_s), o.clearance_m);
  EXPECT_NEAR(hazard->time_s, 10.0 + hazard->position_m.x() / 0.8, 1e-9);
  // Checked only as far as asked: the first 4 s end at x = 3.2 m.
  EXPECT_FALSE(FirstHazard(*map_, Straight, 10.0, 14.0, o));
}

TEST_F(SafetyMonitorTest, APathAlongsideTheWallAtTheMarginIsSafe) {
  MapWall();
  SafetyCheckOptions o;
  // Parallel to the wall, 0.35 m from its voxel centres: safe; 0.2 m: not.
  const auto along = [](double x) { return [x](double t) { return Eigen::Vector3d(x, -1.0 + 0.2 * t, 1.5); }; };
  EXPECT_FALSE(FirstHazard(*map_, along(5.05 - 0.35), 0.0, 8.0, o));
  EXPECT_TRUE(FirstHazard(*map_, along(5.05 - 0.2), 0.0, 8.0, o));
}

TEST(StoppingPointTest, BrakesWithinTheLimits) {
  const Eigen::Vector3d p(1, 2, 3);
  EXPECT_EQ(StoppingPoint(p, Eigen::Vector3d::Zero(), 1.0), p);
  // 0.8 m/s at 1 m/s^2: 0.32 m ahead.
  const Eigen::Vector3d stop = StoppingPoint(p, Eigen::Vector3d(0, 0.8, 0), 1.0);
  EXPECT_NEAR((stop - p - Eigen::Vector3d(0, 0.32, 0)).norm(), 0.0, 1e-12);
}

}  // namespace
}  // namespace predrecon::client
