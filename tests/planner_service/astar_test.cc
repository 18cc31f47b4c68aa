#include "planner_service/astar.h"

#include <gtest/gtest.h>

namespace predrecon::planner {
namespace {

// A 4 x 4 x 2 m map, all free, with a wall at x = 2 m that leaves a gap
// at y > 3.2 m unless `closed`.
class PathFinderTest : public ::testing::Test {
 protected:
  void Build(bool closed, bool leave_unknown_band = false) {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(4, 4, 2));
    map_ = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
    std::vector<Eigen::Vector3i> occupied;
    VoxelState before, after;
    for (int z = 0; z < 20; ++z)
      for (int y = 0; y < 40; ++y)
        for (int x = 0; x < 40; ++x) {
          const Eigen::Vector3i v(x, y, z);
          const bool wall = x == 20 && (closed || y < 32);
          if (leave_unknown_band && x >= 28 && x <= 30) continue;  // never observed
          for (int k = 0; k < 3; ++k) map_->Update(v, wall, &before, &after);
          if (wall) occupied.push_back(v);
        }
    esdf_ = Esdf::Create(map_.get()).value();
    esdf_->Update(occupied, {});
  }
  PathOptions Options() const {
    PathOptions o;
    o.clearance_m = 0.3;
    o.time_budget_ms = 1000;
    return o;
  }
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
};

TEST_F(PathFinderTest, StraightWhenNothingIsInTheWay) {
  Build(false);
  PathFinder finder(map_.get(), esdf_.get(), Options());
  const PathResult r = finder.FindPath({0.5, 0.5, 1}, {1.5, 3.5, 1});
  EXPECT_EQ(r.status, PathStatus::kStraight);
  EXPECT_NEAR(r.length_m, std::sqrt(1.0 + 9.0), 1e-9);
}

TEST_F(PathFinderTest, GoesAroundAWallThroughTheGap) {
  Build(false);
  PathFinder finder(map_.get(), esdf_.get(), Options());
  const Eigen::Vector3d start(1.0, 1.0, 1.0), goal(3.0, 1.0, 1.0);
  const PathResult r = finder.FindPath(start, goal);
  ASSERT_EQ(r.status, PathStatus::kFound) << PathStatusName(r.status);
  EXPECT_EQ(r.waypoints_m.front(), start);
  EXPECT_EQ(r.waypoints_m.back(), goal);
  // Through the gap (y > 3.2 m plus clearance): at least 2 * sqrt(1 + 2.5^2) long.
  EXPECT_GT(r.length_m, 2 * std::sqrt(1.0 + 2.5 * 2.5) - 0.2);
  EXPECT_LT(r.length_m, 8.0);
  for (std::size_t i = 1; i < r.waypoints_m.size(); ++i) {
    EXPECT_TRUE(finder.SegmentFree(r.waypoints_m[i - 1], r.waypoints_m[i]));
  }
  bool through_gap = false;
  for (const auto& w : r.waypoints_m) through_gap |= w.y() > 3.2;
  EXPECT_TRUE(through_gap);
}

TEST_F(PathFinderTest, NoPathThroughAClosedWall) {
  Build(true);
  PathOptions o = Options();
  o.grid_step_vox = 4;  // a coarse grid exhausts the space quickly
  PathFinder finder(map_.get(), esdf_.get(), o);
  const PathResult r = finder.FindPath({1.0, 1.0, 1.0}, {3.0, 1.0, 1.0});
  EXPECT_EQ(r.status, PathStatus::kNoPath);
  EXPECT_FALSE(r.found());
  EXPECT_TRUE(std::isinf(r.length_m));
}

TEST_F(PathFinderTest, BlockedEndsAndUnknownSpace) {
  Build(false, /*leave_unknown_band=*/true);
  PathFinder finder(map_.get(), esdf_.get(), Options());
  EXPECT_EQ(finder.FindPath({2.0, 1.0, 1.0}, {1.0, 1.0, 1.0}).status, PathStatus::kStartBlocked);
  EXPECT_EQ(finder.FindPath({1.0, 1.0, 1.0}, {2.02, 1.0, 1.0}).status, PathStatus::kGoalBlocked);
  // The unknown band at x = 2.8-3.1 m cuts the far side off unless unknown counts as free.
  EXPECT_EQ(finder.FindPath({2.5, 3.6, 1.0}, {3.6, 3.6, 1.0}).status, PathStatus::kNoPath);
  PathOptions o = Options();
  o.unknown_is_free = true;
  EXPECT_EQ(PathFinder(map_.get(), esdf_.get(), o).FindPath({2.5, 3.6, 1.0}, {3.6, 3.6, 1.0}).status,
            PathStatus::kStraight);
}

TEST_F(PathFinderTest, BudgetAndStopConditionEndTheSearch) {
  Build(true);
  PathOptions o = Options();
  o.grid_step_vox = 1;
  o.max_expansions = 50;
  EXPECT_EQ(PathFinder(map_.get(), esdf_.get(), o).FindPath({1.0, 1.0, 1.0}, {3.0, 1.0, 1.0}).status,
            PathStatus::kOutOfBudget);
  o.max_expansions = 1000000;
  const StopCondition expired(absl::Now() - absl::Seconds(1));
  EXPECT_EQ(PathFinder(map_.get(), esdf_.get(), o).FindPath({1.0, 1.0, 1.0}, {3.0, 1.0, 1.0}, expired).status,
            PathStatus::kOutOfBudget);
}

TEST(PathOptionsTest, Validate) {
  EXPECT_TRUE(PathOptions().Validate().ok());
  PathOptions o;
  o.grid_step_vox = 0;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace predrecon::planner
