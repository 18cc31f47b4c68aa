#include "planner_service/global_tour.h"

#include <gtest/gtest.h>

namespace predrecon::planner {
namespace {

class GlobalTourTest : public ::testing::Test {
 protected:
  void SetUp() override {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(-10, -10, 0), Eigen::Vector3d(10, 10, 4));
    map_ = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
    VoxelState before, after;
    for (int z = 0; z < 40; ++z)
      for (int y = 0; y < 200; ++y)
        for (int x = 0; x < 200; ++x) map_->Update({x, y, z}, false, &before, &after);
    esdf_ = Esdf::Create(map_.get()).value();
    PathOptions po;
    po.clearance_m = 0.3;
    paths_ = std::make_unique<PathFinder>(map_.get(), esdf_.get(), po);
  }
  static Pose4 At(double x, double y, double yaw = 0) {
    Pose4 p;
    p.position_m = {x, y, 2};
    p.yaw_rad = yaw;
    return p;
  }
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
  std::unique_ptr<PathFinder> paths_;
};

TEST_F(GlobalTourTest, MotionAndConsistencyCosts) {
  GlobalTourOptions o;
  EXPECT_NEAR(MotionCost(0.85, 0.0, 0.5, o), 1.0 + 1.0, 1e-12);
  EXPECT_NEAR(MotionCost(0.0, 3.0, -3.0, o), (2 * M_PI - 6.0) / 0.5, 1e-12);  // the shorter way round
  EXPECT_NEAR(ConsistencyCost({0, 0, 0}, {0, 5, 0}, {1, 0, 0}), M_PI / 2, 1e-12);
  EXPECT_NEAR(ConsistencyCost({0, 0, 0}, {5, 0, 0}, {1, 0, 0}), 0.0, 1e-12);
  EXPECT_EQ(ConsistencyCost({0, 0, 0}, {5, 0, 0}, {0, 0, 0}), 0.0);
}

TEST_F(GlobalTourTest, VisitsPointsOnALineInOrderAndTheMatrixFollowsEq9) {
  std::vector<Pose4> views;
  for (int i : {3, 1, 4, 2}) views.push_back(At(2.0 * i - 8, 0));
  auto tour = PlanGlobalTour(At(-8, 0), Eigen::Vector3d::UnitX(), views, *paths_, GlobalTourOptions());
  ASSERT_TRUE(tour.ok()) << tour.status();
  EXPECT_EQ(tour->order, (std::vector<int>{1, 3, 0, 2}));  // x = -6, -4, -2, 0
  EXPECT_EQ(tour->costs.rows(), 5);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(tour->costs(k, 0), 0.0);  // free return
  EXPECT_NEAR(tour->costs(1, 2), 4.0 / 0.85, 1e-9);                 // c_g between views
  EXPECT_EQ(tour->unreachable_pairs, 0);
}

TEST_F(GlobalTourTest, ConsistencyCostKeepsTheLastDirection) {
  // Two views at the same distance left and right; the last direction was +x.
  const std::vector<Pose4> views = {At(-4, 0, M_PI), At(4, 0, 0)};
  auto right = PlanGlobalTour(At(0, 0), Eigen::Vector3d::UnitX(), views, *paths_, GlobalTourOptions());
  ASSERT_TRUE(right.ok());
  EXPECT_EQ(right->order.front(), 1);
  auto left = PlanGlobalTour(At(0, 0), -Eigen::Vector3d::UnitX(), views, *paths_, GlobalTourOptions());
  ASSERT_TRUE(left.ok());
  EXPECT_EQ(left->order.front(), 0);
  // Start row: beta1 * c_g + beta2 * c_GC (node 1 is the left view, node 2 the right one).
  const double cg_left = 4.0 / 0.85 + M_PI / 0.5, cg_right = 4.0 / 0.85;
  EXPECT_NEAR(right->costs(0, 1), cg_left + 5.0 * M_PI, 1e-9);
  EXPECT_NEAR(right->costs(0, 2), cg_right, 1e-9);
}

TEST_F(GlobalTourTest, ExpiredDeadlineIsReported) {
  std::vector<Pose4> views;
  for (int i = 0; i < 30; ++i) views.push_back(At(-8 + 0.5 * i, (i % 5) - 2.0));
  const StopCondition expired(absl::Now() - absl::Seconds(1));
  auto tour = PlanGlobalTour(At(0, 0), Eigen::Vector3d::Zero(), views, *paths_, GlobalTourOptions(), expired);
  // Every segment is free, so no search runs; the ATSP returns its start tour marked cut short.
  ASSERT_TRUE(tour.ok()) << tour.status();
  EXPECT_EQ(tour->order.size(), views.size());
  EXPECT_TRUE(tour->atsp.cut_short);
}

}  // namespace
}  // namespace predrecon::planner
