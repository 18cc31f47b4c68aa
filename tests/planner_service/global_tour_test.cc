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
  // Paths at 0.3 m clearance with room for long searches round the wall.
  static PathOptions Patient() {
    PathOptions o;
    o.clearance_m = 0.3;
    o.max_expansions = 1000000;
    return o;
  }
  // A wall along x = 0 for y < 2 m, at all heights, into the map and the ESDF.
  void AddWall() {
    VoxelState before, after;
    std::vector<Eigen::Vector3i> wall;
    for (int z = 0; z < 40; ++z)
      for (int y = 0; y < 120; ++y)
        for (int x = 99; x <= 100; ++x) {
          for (int k = 0; k < 10 && after != VoxelState::kOccupied; ++k) map_->Update({x, y, z}, true, &before, &after);
          after = VoxelState::kUnknown;
          wall.emplace_back(x, y, z);
        }
    esdf_->Update(wall, {});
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

TEST_F(GlobalTourTest, BlockedPairsGoAlongChainsOfFreeSegments) {
  // A wall along x = 0 for y < 2 (all heights) between two viewpoints; a third
  // one beyond its end sees both.
  AddWall();
  const std::vector<Pose4> views = {At(-3, -5), At(3, -5), At(0, 6)};
  GlobalTourOptions options;
  auto tour = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, *paths_, options);
  ASSERT_TRUE(tour.ok()) << tour.status();
  EXPECT_EQ(tour->unreachable_pairs, 0);
  EXPECT_GE(tour->chained_pairs, 2);  // (current, B) and (A, B)
  EXPECT_EQ(tour->path_queries, 0);
  // A -> B costs the way through C.
  const double via_c = (views[0].position_m - views[2].position_m).norm() + (views[2].position_m - views[1].position_m).norm();
  EXPECT_NEAR(tour->costs(1, 2), MotionCost(via_c, 0, 0, options), 1e-9);
  // Without C, A* goes around the wall's end (given the expansions): shorter than
  // via C, longer than straight.
  const PathFinder paths(map_.get(), esdf_.get(), Patient());
  options.path_search_expansions = 10000000;
  auto direct = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), {views[0], views[1]}, paths, options);
  ASSERT_TRUE(direct.ok()) << direct.status();
  EXPECT_GT(direct->path_queries, 0);
  EXPECT_EQ(direct->unreachable_pairs, 0);
  EXPECT_LT(direct->costs(1, 2), MotionCost(via_c, 0, 0, options));
  EXPECT_GT(direct->costs(1, 2), MotionCost(6.0, 0, 0, options));
}

TEST_F(GlobalTourTest, PathsFoundJoinTheChainsAndSpareTheirSearches) {
  // A wall along x = 0 for y < 2; all views on its two sides, none beyond its
  // end: no chain of free segments crosses it, A* must go round.
  AddWall();
  const PathFinder paths(map_.get(), esdf_.get(), Patient());
  const std::vector<Pose4> views = {At(-3, -5), At(-2, -3), At(3, -5), At(2, -3)};
  GlobalTourOptions joined;
  joined.path_search_expansions = 10000000;
  GlobalTourOptions each = joined;
  each.chain_found_paths = false;
  for (int threads : {1, 2}) {
    joined.threads = each.threads = threads;
    auto a = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, paths, joined);
    auto b = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, paths, each);
    ASSERT_TRUE(a.ok() && b.ok());
    // Without: each of the 3 x 2 pairs across the wall is searched. With:
    // the current pose's two (always searched), and then none: a chain
    // through the current pose joins the views' pairs across.
    EXPECT_EQ(b->path_queries, 6) << threads;
    EXPECT_EQ(a->path_queries, 2) << threads;
    for (int j = 1; j < 5; ++j) EXPECT_EQ(a->costs(0, j), b->costs(0, j)) << j;  // the drone's row: its own paths
    EXPECT_GT(a->chained_pairs, b->chained_pairs) << threads;
    EXPECT_EQ(a->unreachable_pairs, 0);
    EXPECT_EQ(b->unreachable_pairs, 0);
    // A chain is a flyable path (an upper bound): never shorter than the
    // pair's own search, and never unreachable.
    for (int i = 0; i < 5; ++i)
      for (int j = 1; j < 5; ++j) {
        if (i == j) continue;
        EXPECT_GE(a->costs(i, j), b->costs(i, j) - 1e-9) << i << "," << j;
        EXPECT_LT(a->costs(i, j), joined.unreachable_cost_s) << i << "," << j;
      }
    if (threads == 2) continue;
    joined.threads = 2;
    auto c = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, paths, joined);
    ASSERT_TRUE(c.ok());
    EXPECT_EQ(c->costs, a->costs);
    EXPECT_EQ(c->path_queries, a->path_queries);
  }
}

TEST_F(GlobalTourTest, ASearchAPathFoundBeforeItWouldJoinIsNotRunBesideIt) {
  // The drone and two views east of the wall, one view west of it: the
  // searches are the drone's to the west view, then the west view's to the
  // two east ones, which the drone's path joins through the drone.
  AddWall();
  const PathFinder paths(map_.get(), esdf_.get(), Patient());
  const std::vector<Pose4> views = {At(-3, -5), At(3, -5), At(2, -3)};
  GlobalTourOptions options;
  options.path_search_expansions = 10000000;
  auto one = PlanGlobalTour(At(3, -6), Eigen::Vector3d::Zero(), views, paths, options);
  options.threads = 2;
  auto two = PlanGlobalTour(At(3, -6), Eigen::Vector3d::Zero(), views, paths, options);
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_EQ(one->path_queries, 1);
  EXPECT_EQ(two->path_queries, 1);
  EXPECT_EQ(two->path_searches_dropped, 0);  // the west view's search waited, then was not needed
  EXPECT_EQ(two->costs, one->costs);
  EXPECT_EQ(two->chained_pairs, one->chained_pairs);
  EXPECT_GT(two->chained_pairs, 0);
}

TEST_F(GlobalTourTest, TheMatrixIsTheSameOnSeveralThreads) {
  AddWall();
  std::vector<Pose4> views;
  for (int i = 0; i < 12; ++i) views.push_back(At(-4 + (i % 4) * 2.5, -5 + (i / 4) * 4.5));
  GlobalTourOptions serial;
  serial.path_search_expansions = 0;  // straight segments and chains only
  auto reference = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, *paths_, serial);
  ASSERT_TRUE(reference.ok()) << reference.status();
  for (int threads : {2, 4}) {
    GlobalTourOptions parallel = serial;
    parallel.threads = threads;
    auto tour = PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, *paths_, parallel);
    ASSERT_TRUE(tour.ok()) << tour.status();
    EXPECT_EQ(tour->costs, reference->costs) << threads << " threads";
    EXPECT_EQ(tour->chained_pairs, reference->chained_pairs);
  }
  serial.threads = 0;
  EXPECT_FALSE(PlanGlobalTour(At(-3, -6), Eigen::Vector3d::Zero(), views, *paths_, serial).ok());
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
