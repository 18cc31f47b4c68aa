#include "spm_service/baselines.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace predrecon::spm {
namespace {

// Area-weighted samples of a box's four walls and roof (no floor), rotated
// by `yaw` about z: a building's exterior.
PointCloud3f BoxSurface(const Eigen::Vector3f& size, float yaw, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float areas[5] = {size.y() * size.z(), size.y() * size.z(), size.x() * size.z(), size.x() * size.z(),
                          size.x() * size.y()};
  const float total = areas[0] + areas[1] + areas[2] + areas[3] + areas[4];
  const Eigen::Matrix3f r = Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  PointCloud3f cloud;
  for (int i = 0; i < n; ++i) {
    float t = u(rng) * total;
    int face = 0;
    while (face < 4 && t >= areas[face]) t -= areas[face++];
    const float a = u(rng) - 0.5f, b = u(rng) - 0.5f;
    Eigen::Vector3f p;
    switch (face) {
      case 0: p = {-0.5f, a, b}; break;
      case 1: p = {0.5f, a, b}; break;
      case 2: p = {a, -0.5f, b}; break;
      case 3: p = {a, 0.5f, b}; break;
      default: p = {a, b, 0.5f}; break;
    }
    p = p.cwiseProduct(size) + Eigen::Vector3f(0, 0, size.z() / 2);
    cloud.points_m.push_back(r * p);
  }
  return cloud;
}

// Fraction of `truth` within `radius` of some point of `cloud` (brute force).
double Recall(const PointCloud3f& truth, const PointCloud3f& cloud, float radius) {
  int hit = 0;
  for (const Eigen::Vector3f& t : truth.points_m) {
    for (const Eigen::Vector3f& p : cloud.points_m) {
      if ((p - t).squaredNorm() < radius * radius) {
        ++hit;
        break;
      }
    }
  }
  return static_cast<double>(hit) / truth.size();
}

PointCloud3f Keep(const PointCloud3f& cloud, bool (*keep)(const Eigen::Vector3f&)) {
  PointCloud3f out;
  for (const Eigen::Vector3f& p : cloud.points_m)
    if (keep(p)) out.points_m.push_back(p);
  return out;
}

TEST(MirrorCompletionTest, CompletesAHalfSeenSymmetricBox) {
  const PointCloud3f truth = BoxSurface({10, 6, 5}, 0.0f, 3000, 1);
  // Seen: all but the x > 1.5, y > 0 corner (part of two walls and the roof):
  // both symmetry planes have evidence. (With only one end of a box seen,
  // every plane between its middle and the far end fits equally well.)
  const PointCloud3f seen = Keep(BoxSurface({10, 6, 5}, 0.0f, 6000, 2),
                                 [](const Eigen::Vector3f& p) { return !(p.x() > 1.5f && p.y() > 0.0f); });
  const double before = Recall(truth, seen, 0.4f);
  const PointCloud3f completed = MirrorCompletion(seen);
  const double after = Recall(truth, completed, 0.4f);
  EXPECT_LT(before, 0.85);
  EXPECT_GT(after, 0.97) << "before " << before;
  EXPECT_GE(completed.size(), seen.size());
  // The input comes first, unchanged.
  for (std::size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(completed.points_m[i], seen.points_m[i]);
}

TEST(MirrorCompletionTest, EmptyInputGivesEmptyOutput) { EXPECT_TRUE(MirrorCompletion(PointCloud3f{}).empty()); }

TEST(BoxCompletionTest, AddedPointsLieOnTheRotatedBox) {
  const float yaw = 0.5f;
  const PointCloud3f truth = BoxSurface({12, 5, 4}, yaw, 3000, 3);
  // Seen: both ends of the box; the middle of the long walls and most of the roof are not.
  PointCloud3f seen;
  const Eigen::Matrix3f r_inv = Eigen::AngleAxisf(-yaw, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  for (const Eigen::Vector3f& p : BoxSurface({12, 5, 4}, yaw, 6000, 4).points_m) {
    const Eigen::Vector3f q = r_inv * p;
    if (std::abs(q.x()) > 3.0f) seen.points_m.push_back(p);
  }
  BoxOptions options;
  options.samples = 2000;
  const PointCloud3f completed = BoxCompletion(seen, options);
  ASSERT_EQ(completed.size(), seen.size() + 2000);
  // Every added point lies on a face of the true box (within 0.15 m).
  for (std::size_t i = seen.size(); i < completed.size(); ++i) {
    const Eigen::Vector3f q = r_inv * completed.points_m[i];
    const float d_face = std::min({std::abs(std::abs(q.x()) - 6.0f), std::abs(std::abs(q.y()) - 2.5f),
                                   std::abs(q.z() - 4.0f)});
    ASSERT_LT(d_face, 0.15f) << q.transpose();
  }
  EXPECT_GT(Recall(truth, completed, 0.4f), 0.95);
}

}  // namespace
}  // namespace predrecon::spm
