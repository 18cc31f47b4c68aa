#include "planner_service/astar.h"

#include <cmath>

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

TEST_F(PathFinderTest, SearchesFromOneStartShareTheirMoveChecksAndFindTheSame) {
  Build(false);
  PathFinder finder(map_.get(), esdf_.get(), Options());
  PathFinder other(map_.get(), esdf_.get(), Options());
  const Eigen::Vector3d start(1.0, 1.0, 1.0), start2(1.2, 0.8, 1.1);
  const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> queries = {
      {start, {3.0, 1.0, 1.0}}, {start, {3.2, 0.6, 1.4}}, {start, {2.8, 2.0, 0.8}},
      {start2, {3.0, 1.0, 1.0}}, {start, {3.0, 1.5, 1.2}}};
  PathSearchCache cache;
  int found = 0;
  for (const auto& [a, b] : queries) {
    const PathResult alone = finder.FindPath(a, b);
    const PathResult shared = finder.FindPath(a, b, {}, &cache);
    ASSERT_EQ(shared.status, alone.status) << PathStatusName(shared.status);
    EXPECT_EQ(shared.expansions, alone.expansions);
    EXPECT_EQ(shared.waypoints_m, alone.waypoints_m);
    EXPECT_EQ(shared.length_m, alone.length_m);
    EXPECT_GT(cache.cells(), 0u);
    found += shared.status == PathStatus::kFound;
  }
  EXPECT_EQ(found, static_cast<int>(queries.size()));  // all around the wall: A* ran every time
  // A cache of another finder's grid (or another start's) is started afresh.
  const PathResult again = other.FindPath(start, {2.9, 2.4, 1.0}, {}, &cache);
  PathSearchCache fresh;
  EXPECT_EQ(again.waypoints_m, other.FindPath(start, {2.9, 2.4, 1.0}, {}, &fresh).waypoints_m);
  EXPECT_EQ(cache.cells(), fresh.cells());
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

// A wall 3 m tall at x = 3 m, seen (occupied) with the space in front of it
// known free up to z = 3 m; above, everything is unknown, as it is for a
// camera pitched down that never looked up there. The depth camera: -17 deg
// pitch, 46.8 deg vertical field of view (the mission's).
class BlindMovesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(6, 6, 6));
    map_ = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
    std::vector<Eigen::Vector3i> occupied;
    VoxelState before, after;
    for (int z = 0; z < 30; ++z)
      for (int y = 0; y < 60; ++y)
        for (int x = 0; x < 60; ++x) {
          const Eigen::Vector3i v(x, y, z);
          const bool wall = x == 30;
          if (x > 30) continue;  // behind the wall: never seen
          for (int k = 0; k < 3; ++k) map_->Update(v, wall, &before, &after);
          if (wall) occupied.push_back(v);
        }
    esdf_ = Esdf::Create(map_.get()).value();
    esdf_->Update(occupied, {});
  }
  PathOptions Options(bool blind) const {
    PathOptions o;
    o.clearance_m = 0.3;
    o.unknown_is_free = true;
    if (blind) o.blind = BlindMovesOfCamera(-17.0 * M_PI / 180, 46.8 * M_PI / 180, /*ground_m=*/0.0, map_.get(), esdf_.get());
    return o;
  }
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
};

TEST_F(BlindMovesTest, TheCameraSeesLevelAndDownwardMovesOnly) {
  const BlindMoves blind = Options(true).blind;
  ASSERT_TRUE(blind.enabled());
  // The top of the view is 6.4 deg up, less the 3 deg margin; the bottom 40.4 deg down.
  EXPECT_NEAR(std::atan(blind.max_rise_tan) * 180 / M_PI, 3.4, 1e-9);
  EXPECT_NEAR(std::atan(blind.max_drop_tan) * 180 / M_PI, 37.4, 1e-9);
  EXPECT_FALSE(blind.IsBlind({1, 0, 0}));
  EXPECT_FALSE(blind.IsBlind({1, 0, 0.05}));
  EXPECT_TRUE(blind.IsBlind({1, 0, 0.1}));
  EXPECT_TRUE(blind.IsBlind({0, 0, 1}));
  EXPECT_FALSE(blind.IsBlind({0, 1, -0.7}));
  EXPECT_TRUE(blind.IsBlind({0, 0, -1}));
  EXPECT_FALSE(blind.IsBlind({0, 0, 0}));
}

TEST_F(BlindMovesTest, NoBlindClimbIntoUnknownSpaceBesideTheWall) {
  const Eigen::Vector3d start(2.3, 3.0, 2.5), top(2.3, 3.0, 5.0);
  // Without the rule, unknown counts as free: straight up beside the wall.
  const PathFinder plain(map_.get(), esdf_.get(), Options(false));
  EXPECT_TRUE(plain.SegmentFree(start, top));
  EXPECT_EQ(plain.FindPath(start, top).status, PathStatus::kStraight);
  // With it, the climb may not enter the unknown space next to the wall
  // (an eave could hang there unseen); level moves may.
  const PathFinder finder(map_.get(), esdf_.get(), Options(true));
  EXPECT_FALSE(finder.SegmentFree(start, top));
  EXPECT_FALSE(finder.Traversable({2.3, 3.0, 3.5}, Eigen::Vector3d(0, 0, 1)));
  EXPECT_TRUE(finder.Traversable({2.3, 3.0, 3.5}, Eigen::Vector3d(0, 1, 0)));
  EXPECT_TRUE(finder.SegmentFree({2.3, 1.0, 3.5}, {2.3, 5.0, 3.5}));
  // A wall seen up to 3 m may go on unseen above it: no blind climb beside
  // it higher up either, but in the open 1.7 m out there is.
  EXPECT_FALSE(finder.Traversable({2.3, 3.0, 5.5}, Eigen::Vector3d(0, 0, 1)));
  EXPECT_TRUE(finder.Traversable({1.3, 3.0, 5.5}, Eigen::Vector3d(0, 0, 1)));
  // The path it finds climbs away from the wall: every unknown point of a
  // steep leg is more than a metre from it, and every leg passes the check.
  const PathResult r = finder.FindPath(start, top);
  ASSERT_TRUE(r.found()) << PathStatusName(r.status);
  EXPECT_EQ(r.status, PathStatus::kFound);
  EXPECT_GT(r.length_m, 2.5 + 0.5);  // out from the wall and back
  for (std::size_t i = 1; i < r.waypoints_m.size(); ++i) {
    const Eigen::Vector3d a = r.waypoints_m[i - 1], b = r.waypoints_m[i];
    EXPECT_TRUE(finder.SegmentFree(a, b));
    if (!finder.options().blind.IsBlind(b - a)) continue;
    for (int k = 0; k <= 50; ++k) {
      const Eigen::Vector3d q = a + (b - a) * (k / 50.0);
      if (map_->State(map_->VoxelIndex(q)) == VoxelState::kUnknown) {
        EXPECT_LT(q.x(), 3.0 - 1.0) << q.transpose();
      }
    }
  }
  // Far from the wall the sky is open: straight up.
  EXPECT_EQ(finder.FindPath({0.8, 3.0, 2.5}, {0.8, 3.0, 5.0}).status, PathStatus::kStraight);
}

TEST(PathOptionsTest, Validate) {
  EXPECT_TRUE(PathOptions().Validate().ok());
  PathOptions o;
  o.grid_step_vox = 0;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace predrecon::planner
