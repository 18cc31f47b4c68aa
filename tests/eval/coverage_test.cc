#include "eval/coverage.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/building_generator.h"
#include "sim/renderer.h"
#include "sim/views.h"

namespace predrecon::eval {
namespace {

TEST(CoverageTest, NeedsTwoViewsWithATriangulationAngle) {
  auto scene = sim::BuiltInScene("box_house");
  ASSERT_TRUE(scene.ok());
  auto world = sim::Renderer::Create(*scene);
  ASSERT_TRUE(world.ok());
  const PinholeCamera camera = PinholeCamera::FromFov(320, 180, 80 * M_PI / 180, 60 * M_PI / 180, 0.25, 11.0);
  CoverageOptions o;
  o.points_per_m2 = 20;
  auto coverage = CoverageEvaluator::Create(&*world, *scene, camera, o);
  ASSERT_TRUE(coverage.ok()) << coverage.status();
  ASSERT_GT(coverage->total(), 1000);
  const Eigen::Vector3d front(0, -8, 2.5), at(0, 0, 2.0);
  coverage->AddView(sim::LookAt(front, at));
  EXPECT_EQ(coverage->covered_count(), 0);  // one view covers nothing
  EXPECT_GT(coverage->seen_share(), 0.1);
  coverage->AddView(sim::LookAt(front + Eigen::Vector3d(0.1, 0, 0), at));  // < 1 degree apart
  EXPECT_EQ(coverage->covered_count(), 0);
  coverage->AddView(sim::LookAt(front + Eigen::Vector3d(2.0, 0, 0), at));  // ~ 14 degrees apart
  EXPECT_GT(coverage->coverage(), 0.1);
  EXPECT_LT(coverage->coverage(), 0.5);  // the back and the roof are not seen
  // The back side is hidden from the front: views from behind add to it.
  const double before = coverage->coverage();
  const Eigen::Vector3d back(0, 8, 2.5);
  coverage->AddView(sim::LookAt(back, at));
  coverage->AddView(sim::LookAt(back + Eigen::Vector3d(2.0, 0, 0), at));
  EXPECT_GT(coverage->coverage(), before + 0.1);
}

}  // namespace
}  // namespace predrecon::eval
