#include "planner_service/viewpoints.h"

#include <gtest/gtest.h>

#include "planner_service/clustering.h"
#include "tests/support/box_world.h"

namespace predrecon::planner {
namespace {

// The box world (tests/support/box_world.h): a 6 x 4 x 3 m box building at
// [5, 11] x [6, 10] x [0, 3] in a 16 x 16 x 8 m map observed free.
class ViewpointTest : public ::testing::Test {
 protected:
  static constexpr float kX0 = testing::BoxWorld::kX0, kX1 = testing::BoxWorld::kX1, kY0 = testing::BoxWorld::kY0,
                         kY1 = testing::BoxWorld::kY1, kZ1 = testing::BoxWorld::kZ1;
  void SetUp() override {
    testing::BoxWorld world = testing::MakeBoxWorld();
    map_ = std::move(world.map);
    esdf_ = std::move(world.esdf);
    camera_ = PinholeCamera::FromFov(1280, 720, 80 * M_PI / 180, 60 * M_PI / 180, 0.25, 11.0);
    options_.flight_bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(16, 16, 8));
    options_.radius_min_m = 2.5;
    options_.radius_max_m = 4.0;
    options_.clearance_m = 0.5;
    options_.height_max_m = 3.0;
  }
  static bool Inside(const Eigen::Vector3d& p) { return testing::BoxWorld::Inside(p); }
  // The box's surface, just outside the shell, with outward normals.
  std::vector<UncoveredPoint> Surface() const {
    std::vector<UncoveredPoint> pts;
    auto face = [&](const Eigen::Vector3f& o, const Eigen::Vector3f& u, const Eigen::Vector3f& v, float lu, float lv,
                    const Eigen::Vector3f& n) {
      for (float a = 0.15f; a < lu - 0.1f; a += 0.2f)
        for (float b = 0.15f; b < lv - 0.1f; b += 0.2f) pts.push_back({o + u * a + v * b, n, true});
    };
    face({kX0, kY0, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, -1, 0});
    face({kX0, kY1, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, 1, 0});
    face({kX0, kY0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {-1, 0, 0});
    face({kX1, kY0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {1, 0, 0});
    face({kX0, kY0, kZ1}, {1, 0, 0}, {0, 1, 0}, 6, 4, {0, 0, 1});
    return pts;
  }
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
  PinholeCamera camera_;
  ViewpointOptions options_;
};

TEST_F(ViewpointTest, VisibilityIsOneInFullViewAndZeroBehindTheBuilding) {
  ViewpointSampler sampler(map_.get(), esdf_.get(), camera_, 0.0, options_, Inside);
  std::vector<Eigen::Vector3f> patch;  // on the -y wall, around (8, 6, 1.5)
  for (float x = 7.5f; x <= 8.5f; x += 0.1f)
    for (float z = 1.0f; z <= 2.0f; z += 0.1f) patch.emplace_back(x, kY0, z);
  Pose4 front;
  front.position_m = {8, 2, 1.5};
  front.yaw_rad = M_PI / 2;  // facing +y, the wall
  EXPECT_DOUBLE_EQ(sampler.VisibilityRatio(front, patch), 1.0);
  Pose4 behind;
  behind.position_m = {8, 14, 1.5};
  behind.yaw_rad = -M_PI / 2;  // facing the building from the far side
  EXPECT_DOUBLE_EQ(sampler.VisibilityRatio(behind, patch), 0.0);
  Pose4 away = front;
  away.yaw_rad = -M_PI / 2;  // the wall is behind the camera
  EXPECT_DOUBLE_EQ(sampler.VisibilityRatio(away, patch), 0.0);
}

TEST_F(ViewpointTest, EveryFaceGetsAViewpointOutsideThatFacesIt) {
  const auto surface = Surface();
  const auto clusters = ClusterSurface(surface, ClusteringOptions());
  ASSERT_GE(clusters.size(), 5u);
  ViewpointSampler sampler(map_.get(), esdf_.get(), camera_, 0.0, options_, Inside);
  int with_view = 0;
  for (const auto& cluster : clusters) {
    std::vector<Eigen::Vector3f> pts;
    for (uint32_t i : cluster.members) pts.push_back(surface[i].position_m);
    const auto views = sampler.Sample(cluster, pts);
    for (const auto& v : views) {
      EXPECT_FALSE(Inside(v.pose.position_m));
      EXPECT_GE(esdf_->VoxelDistance(map_->VoxelIndex(v.pose.position_m)), 0.5);
    }
    if (views.empty()) continue;
    ++with_view;
    const ScoredViewpoint& best = views.front();
    EXPECT_GT(best.visibility_ratio, 0.5) << "cluster at " << cluster.centroid_m.transpose();
    // On the cluster's side and looking at it.
    const Eigen::Vector3d to_cluster = cluster.centroid_m.cast<double>() - best.pose.position_m;
    EXPECT_LT(to_cluster.dot(cluster.normal.cast<double>()), 0.0);
    const Eigen::Vector2d facing(std::cos(best.pose.yaw_rad), std::sin(best.pose.yaw_rad));
    EXPECT_GT(facing.dot(to_cluster.head<2>().normalized()), 0.99);
  }
  EXPECT_EQ(with_view, static_cast<int>(clusters.size()));
}

TEST_F(ViewpointTest, BestIsTheFirstOfSample) {
  // With and without the internal space, for every cluster of the box's surface.
  const std::vector<UncoveredPoint> surface = Surface();
  const std::vector<SurfaceClusterInfo> clusters = ClusterSurface(surface, ClusteringOptions());
  ASSERT_GT(clusters.size(), 4u);
  for (bool with_inside : {false, true}) {
    ViewpointSampler sampler(map_.get(), esdf_.get(), camera_, 0.0, options_,
                             with_inside ? std::function<bool(const Eigen::Vector3d&)>(Inside) : nullptr);
    for (const SurfaceClusterInfo& cluster : clusters) {
      std::vector<Eigen::Vector3f> points;
      for (uint32_t i : cluster.members) points.push_back(surface[i].position_m);
      const std::vector<ScoredViewpoint> all = sampler.Sample(cluster, points);
      ScoredViewpoint best;
      ASSERT_EQ(sampler.Best(cluster, points, &best), !all.empty());
      if (all.empty()) continue;
      EXPECT_EQ(best.pose.position_m, all.front().pose.position_m);
      EXPECT_EQ(best.pose.yaw_rad, all.front().pose.yaw_rad);
      EXPECT_EQ(best.visibility_ratio, all.front().visibility_ratio);
    }
  }
}

}  // namespace
}  // namespace predrecon::planner
