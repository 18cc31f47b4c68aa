#include "planner_service/local_planner.h"

#include <limits>

#include <gtest/gtest.h>

#include "core/esdf.h"
#include "core/voxel_map.h"
#include "planner_service/astar.h"

namespace predrecon::planner {
namespace {

Pose4 Facing(const Eigen::Vector3d& p, const Eigen::Vector3d& target) {
  Pose4 v;
  v.position_m = p;
  v.yaw_rad = std::atan2(target.y() - p.y(), target.x() - p.x());
  return v;
}

// Two viewpoints at distance d from a wall point with normal -y, symmetric
// about the normal, `angle` apart.
std::pair<Pose4, Pose4> Symmetric(double angle, double d) {
  const Eigen::Vector3d c(0, 0, 2);
  const Eigen::Vector3d a = c + d * Eigen::Vector3d(std::sin(angle / 2), -std::cos(angle / 2), 0);
  const Eigen::Vector3d b = c + d * Eigen::Vector3d(-std::sin(angle / 2), -std::cos(angle / 2), 0);
  return {Facing(a, c), Facing(b, c)};
}

TEST(LocalPlannerTest, QualityFollowsEqs10To13) {
  const LocalPlannerOptions o;
  const Eigen::Vector3d c(0, 0, 2), n(0, -1, 0);
  auto [a, b] = Symmetric(22.5 * M_PI / 180, 5.0);
  TriangulationQuality q = Quality(a, b, 1.0, 1.0, c, n, o);
  EXPECT_NEAR(q.s_vis, 1.0, 1e-12);
  EXPECT_NEAR(q.s_dis, 1.0, 1e-12);
  EXPECT_NEAR(q.s_ang, 1.0, 1e-9);  // the desired angle, symmetric about the normal
  // The same pair with half visibility on one side.
  EXPECT_NEAR(Quality(a, b, 1.0, 0.5, c, n, o).s_vis, 0.75, 1e-12);
  // Baseline too small: 2 degrees apart.
  auto [a2, b2] = Symmetric(2.0 * M_PI / 180, 5.0);
  q = Quality(a2, b2, 1.0, 1.0, c, n, o);
  const double x = (2.0 - 22.5) * M_PI / 180 / 0.2;
  EXPECT_NEAR(q.s_ang, std::exp(-x * x), 1e-9);
  EXPECT_LT(q.q(), 0.05);
  // Unequal distances: S_dis = 3 / 6.
  const Pose4 near = Facing(c + Eigen::Vector3d(0, -3, 0), c), far = Facing(c + Eigen::Vector3d(0, -6, 0), c);
  EXPECT_NEAR(Quality(near, far, 1, 1, c, n, o).s_dis, 0.5, 1e-12);
}

TEST(LocalPlannerTest, DijkstraOverLayers) {
  // Layers 1 - 3 - 1; through the middle node 2 is cheapest.
  const double costs[2][3][3] = {{{5, 1, 2}}, {{1, 0, 0}, {9, 0, 0}, {0.5, 0, 0}}};
  auto path = ShortestLayeredPath({1, 3, 1}, [&](int k, int i, int j) { return k == 0 ? costs[0][0][j] : costs[1][i][0]; });
  ASSERT_TRUE(path.ok()) << path.status();
  EXPECT_EQ(*path, (std::vector<int>{0, 2, 0}));
  auto none = ShortestLayeredPath({1, 2, 1}, [](int, int, int) { return std::numeric_limits<double>::infinity(); });
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ShortestLayeredPath({2, 1}, [](int, int, int) { return 1.0; }).status().code(),
            absl::StatusCode::kInvalidArgument);
  const StopCondition expired(absl::Now() - absl::Seconds(1));
  EXPECT_EQ(ShortestLayeredPath({1, 2, 1}, [](int, int, int) { return 1.0; }, expired).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(LocalPlannerTest, PicksTheMvsBetterPathUnlessMotionAloneCounts) {
  // The first triangulation unit decides: from the start S, candidate A is
  // 2 degrees further round the wall point (a short move, a poor baseline),
  // candidate B is S's mirror image about the normal (22.5 degrees: the
  // desired angle, symmetric). The second unit costs the same for both.
  const Eigen::Vector3d c(0, 0, 2), n(0, -1, 0);
  auto on_circle = [&](double deg) {
    const double t = deg * M_PI / 180;
    return Facing(c + 5.0 * Eigen::Vector3d(std::sin(t), -std::cos(t), 0), c);
  };
  const Pose4 start = on_circle(11.25), a = on_circle(9.25), b = on_circle(-11.25);
  const std::vector<Pose4> middle = {a, b};
  auto run = [&](double alpha1) {
    LocalPlannerOptions o;
    o.alpha1 = alpha1;
    auto cost = [&](int k, int, int j) {
      if (k == 1) return 1.0;
      const Pose4& to = middle[j];
      const double cg = MotionCost((to.position_m - start.position_m).norm(), start.yaw_rad, to.yaw_rad, o.motion);
      const double q = std::max(Quality(start, to, 1.0, 1.0, c, n, o).q(), o.min_quality);
      return o.alpha1 / q + (1 - o.alpha1) * cg;
    };
    return ShortestLayeredPath({1, 2, 1}, cost).value();
  };
  EXPECT_NEAR(Quality(start, b, 1, 1, c, n, LocalPlannerOptions()).q(), 1.0, 1e-9);
  EXPECT_LT(Quality(start, a, 1, 1, c, n, LocalPlannerOptions()).q(), 0.1);
  EXPECT_EQ(run(0.8)[1], 1);  // the paper's alpha1: B, the better triangulation
  EXPECT_EQ(run(0.0)[1], 0);  // motion only: A, the shorter move
}

// The layers' path is flown when it is on the way to the goal, and replaced
// by the straight way when it is a detour. Two clusters on a wall facing -y
// at y = 8 (points only, in free space): the layer between them lies 5 m out,
// round y = 3.
TEST(LocalPlannerTest, ADetourThroughTheLayersGivesWayToTheStraightPath) {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(14, 12, 5));
  VoxelMap map = VoxelMap::Create(o).value();
  VoxelState before, after;
  const Eigen::Vector3i n = map.dims_vox();
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x)
        for (int k = 0; k < 3; ++k) map.Update({x, y, z}, false, &before, &after);
  auto esdf = Esdf::Create(&map).value();
  esdf->Update({}, {});
  ViewpointOptions vo;
  vo.flight_bounds_m = o.bounds_m;
  vo.clearance_m = 0.5;
  const ViewpointSampler sampler(&map, esdf.get(), PinholeCamera::FromFov(640, 360, M_PI / 3, M_PI / 4, 0.25, 11.0),
                                 0.0, vo);
  const PathFinder paths(&map, esdf.get());
  std::vector<SurfaceClusterInfo> clusters(2);
  std::vector<std::vector<Eigen::Vector3f>> points(2);
  for (int c = 0; c < 2; ++c) {
    clusters[c].centroid_m = Eigen::Vector3f(6.0f + 2.0f * c, 8.0f, 2.0f);
    clusters[c].normal = Eigen::Vector3f(0, -1, 0);
    for (float dx = -0.5f; dx <= 0.5f; dx += 0.25f)
      for (float dz = -0.5f; dz <= 0.5f; dz += 0.25f) points[c].emplace_back(6.0f + 2.0f * c + dx, 8.0f, 2.0f + dz);
  }
  LocalPlannerOptions options;
  const auto length = [](const LocalPath& p) {
    double l = 0;
    for (std::size_t k = 1; k < p.poses.size(); ++k) l += (p.poses[k].position_m - p.poses[k - 1].position_m).norm();
    return l;
  };
  // Along the wall, 5 m out: the layer's views are on the way.
  const Pose4 start = Facing({4.5, 3, 2}, {6, 8, 2}), goal = Facing({9.5, 3, 2}, {8, 8, 2});
  auto along = PlanLocalPath(start, goal, clusters, points, sampler, paths, options);
  ASSERT_TRUE(along.ok()) << along.status();
  EXPECT_FALSE(along->detour_dropped);
  ASSERT_EQ(along->poses.size(), 3u);
  EXPECT_LE(length(*along), 1.3 * 5.0 + 1.5);
  // From beside the wall to a view 1 m on: the layer's views are 5 m away.
  const Pose4 near = Facing({3, 7.0, 2}, {6, 8, 2}), next = Facing({3, 6.0, 2}, {6, 8, 2});
  auto kept = options;
  kept.max_detour_share = std::numeric_limits<double>::infinity();
  auto detour = PlanLocalPath(near, next, clusters, points, sampler, paths, kept);
  ASSERT_TRUE(detour.ok()) << detour.status();
  ASSERT_EQ(detour->poses.size(), 3u);
  EXPECT_GT(length(*detour), 1.3 * 1.0 + 1.5);
  auto straight = PlanLocalPath(near, next, clusters, points, sampler, paths, options);
  ASSERT_TRUE(straight.ok()) << straight.status();
  EXPECT_TRUE(straight->detour_dropped);
  ASSERT_EQ(straight->poses.size(), 2u);
  EXPECT_EQ(straight->poses[0].position_m, near.position_m);
  EXPECT_EQ(straight->poses[1].position_m, next.position_m);
  // A bound below the straight line is refused.
  auto bad = options;
  bad.max_detour_share = 0.5;
  EXPECT_EQ(PlanLocalPath(near, next, clusters, points, sampler, paths, bad).status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace predrecon::planner
