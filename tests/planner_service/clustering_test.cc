#include "planner_service/clustering.h"

#include <gtest/gtest.h>

namespace predrecon::planner {
namespace {

// The four walls and the roof of a 6 x 4 x 3 m box, sampled every 0.1 m,
// with outward normals.
std::vector<UncoveredPoint> BoxSurface() {
  std::vector<UncoveredPoint> pts;
  auto face = [&](const Eigen::Vector3f& origin, const Eigen::Vector3f& u, const Eigen::Vector3f& v, float lu,
                  float lv, const Eigen::Vector3f& n) {
    for (float a = 0.05f; a < lu; a += 0.1f)
      for (float b = 0.05f; b < lv; b += 0.1f) pts.push_back({origin + u * a + v * b, n, true});
  };
  face({0, 0, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, -1, 0});
  face({0, 4, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, 1, 0});
  face({0, 0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {-1, 0, 0});
  face({6, 0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {1, 0, 0});
  face({0, 0, 3}, {1, 0, 0}, {0, 1, 0}, 6, 4, {0, 0, 1});
  return pts;
}

TEST(ClusteringTest, EveryFaceHasClustersWithItsNormalAndNoClusterSpansTwoFaces) {
  const auto pts = BoxSurface();
  const auto clusters = ClusterSurface(pts, ClusteringOptions());
  ASSERT_FALSE(clusters.empty());
  std::size_t members = 0;
  int per_normal[5] = {0, 0, 0, 0, 0};
  const Eigen::Vector3f normals[5] = {{0, -1, 0}, {0, 1, 0}, {-1, 0, 0}, {1, 0, 0}, {0, 0, 1}};
  for (const auto& c : clusters) {
    members += c.members.size();
    for (uint32_t i : c.members) EXPECT_GT(pts[i].normal.dot(c.normal), 0.99f);  // one face per cluster
    EXPECT_LE(c.radius_m, 2.5f + 1e-3f);
    for (int k = 0; k < 5; ++k) per_normal[k] += c.normal.dot(normals[k]) > 0.99f;
  }
  EXPECT_EQ(members, pts.size());  // nothing lost on a clean surface
  for (int k = 0; k < 5; ++k) EXPECT_GE(per_normal[k], 1) << "face " << k;
  EXPECT_EQ(ClusterSurface(pts, ClusteringOptions()).size(), clusters.size());  // deterministic
}

TEST(ClusteringTest, SmallAndExcessClustersAreDropped) {
  auto pts = BoxSurface();
  pts.push_back({{20, 20, 1}, {1, 0, 0}, true});  // a lone point
  ClusteringOptions o;
  const auto clusters = ClusterSurface(pts, o);
  for (const auto& c : clusters) EXPECT_GE(c.members.size(), 10u);
  o.max_clusters = 3;
  EXPECT_EQ(ClusterSurface(pts, o).size(), 3u);
  o.min_points = 0;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace predrecon::planner
