// Tests of planner_service/offline_planner's CoverSurface: the set cover of
// a surface by view pairs, as the online planner uses it (the whole offline
// plan is flown in tests/client/offline_plan_test.cc).
#include "planner_service/offline_planner.h"

#include <set>

#include <gtest/gtest.h>

#include "planner_service/viewpoints.h"
#include "tests/support/box_world.h"

namespace predrecon::planner {
namespace {

// The box world (tests/support/box_world.h) and its walls and roof to cover.
class CoverSurfaceTest : public ::testing::Test {
 protected:
  using Box = testing::BoxWorld;
  void SetUp() override {
    world_ = testing::MakeBoxWorld();
    problem_.map = world_.map.get();
    problem_.esdf = world_.esdf.get();
    problem_.camera = PinholeCamera::FromFov(320, 180, 80 * M_PI / 180, 50 * M_PI / 180, 0.25, 11.0);
    problem_.camera_pitch_rad = -17.0 * M_PI / 180;
    problem_.flight_bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(16, 16, 8));
    problem_.min_z_m = 1.0;
    // The walls and the roof, one sample per 0.5 m, just outside the shell.
    auto face = [&](const Eigen::Vector3f& o, const Eigen::Vector3f& u, const Eigen::Vector3f& v, float lu, float lv,
                    const Eigen::Vector3f& n) {
      for (float a = 0.25f; a < lu; a += 0.5f)
        for (float b = 0.25f; b < lv; b += 0.5f) {
          problem_.surface.points_m.push_back(o + u * a + v * b + 0.05f * n);
          problem_.surface.normals.push_back(n);
        }
    };
    face({Box::kX0, Box::kY0, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, -1, 0});
    face({Box::kX0, Box::kY1, 0}, {1, 0, 0}, {0, 0, 1}, 6, 3, {0, 1, 0});
    face({Box::kX0, Box::kY0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {-1, 0, 0});
    face({Box::kX1, Box::kY0, 0}, {0, 1, 0}, {0, 0, 1}, 4, 3, {1, 0, 0});
    face({Box::kX0, Box::kY0, Box::kZ1}, {1, 0, 0}, {0, 1, 0}, 6, 4, {0, 0, 1});
    options_.view_distances_m = {3.0, 4.5};
    options_.clearance_m = 0.5;
    options_.min_pair_baseline_m = 1.05;
  }
  static bool Inside(const Eigen::Vector3d& p) { return Box::Inside(p); }
  Box world_;
  OfflinePlanProblem problem_;
  OfflinePlannerOptions options_;
};

TEST_F(CoverSurfaceTest, CoversTheBoxWithAdmissiblePairsEachSampleOnce) {
  auto cover = CoverSurface(problem_, options_);
  ASSERT_TRUE(cover.ok()) << cover.status();
  ASSERT_GE(cover->views.size(), 4u);
  EXPECT_LT(cover->views.size(), problem_.surface.size() / 4);  // a view covers many samples
  std::set<int> claimed;
  for (const CoverView& view : cover->views) {
    EXPECT_FALSE(view.samples.empty());
    for (int i : view.samples) {
      EXPECT_TRUE(claimed.insert(i).second) << "sample " << i << " in two views";
      EXPECT_TRUE(cover->coverable[i]);
    }
    for (const Eigen::Vector3d& p : {view.pose.position_m, view.pair_start_m, view.pair_end_m}) {
      EXPECT_FALSE(Inside(p)) << p.transpose();
      EXPECT_GE(world_.esdf->Distance(p), options_.clearance_m - 1e-6) << p.transpose();
      EXPECT_GE(p.z(), problem_.min_z_m);
    }
    EXPECT_GE((view.pair_end_m - view.pair_start_m).norm(), options_.min_pair_baseline_m - 1e-9);
    EXPECT_NEAR(view.pair_start_m.z(), view.pair_end_m.z(), 1e-9);
  }
  // The low parts of the walls are below the minimum height's views at
  // -17 deg, but nearly all of the box is covered.
  EXPECT_GE(claimed.size(), 0.9 * problem_.surface.size());
}

TEST_F(CoverSurfaceTest, NoViewInForbiddenSpaceOrWhereAViewWasTaken) {
  auto first = CoverSurface(problem_, options_);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_FALSE(first->views.empty());
  const Pose4 taken = first->views.front().pose;
  problem_.forbidden = [](const Eigen::Vector3d& p) { return p.y() < 6.0; };  // the whole -y side
  problem_.taken = [&taken](const Pose4& v) { return SameView(v, taken, 1.0, 0.3); };
  auto cover = CoverSurface(problem_, options_);
  ASSERT_TRUE(cover.ok()) << cover.status();
  ASSERT_FALSE(cover->views.empty());
  for (const CoverView& view : cover->views) {
    EXPECT_GE(view.pair_start_m.y(), 6.0);
    EXPECT_GE(view.pair_end_m.y(), 6.0);
    EXPECT_FALSE(SameView(view.pose, taken, 1.0, 0.3));
  }
}

TEST_F(CoverSurfaceTest, PreferredViewsAreKeptWhereTheyStillServe) {
  auto first = CoverSurface(problem_, options_);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_GE(first->views.size(), 2u);
  // Half of the surface covered since (the samples of every other view): the
  // rest's views are kept, as preferred, rather than chosen anew (with the
  // weight 1 of the sampled candidates, none was).
  std::vector<uint8_t> target(problem_.surface.size(), 1);
  std::vector<CoverView> kept;
  for (std::size_t k = 0; k < first->views.size(); ++k) {
    if (k % 2 == 0) {
      for (int i : first->views[k].samples) target[i] = 0;
    } else {
      // Moved up a little: no sampled candidate is there.
      CoverView view = first->views[k];
      for (Eigen::Vector3d* p : {&view.pose.position_m, &view.pair_start_m, &view.pair_end_m}) p->z() += 0.2;
      kept.push_back(view);
    }
  }
  problem_.target = target;
  problem_.preferred = kept;
  problem_.preferred_weight = 1.5;
  auto again = CoverSurface(problem_, options_);
  ASSERT_TRUE(again.ok()) << again.status();
  int found = 0;
  for (const CoverView& view : kept) {
    for (const CoverView& v : again->views) found += (v.pose.position_m - view.pose.position_m).norm() < 1e-9;
  }
  EXPECT_GE(found, static_cast<int>(kept.size()) - 1);  // all but a redundant one
  EXPECT_LE(again->views.size(), kept.size() + 2);
}

TEST_F(CoverSurfaceTest, BadInputIsAClearError) {
  OfflinePlanProblem no_map = problem_;
  no_map.map = nullptr;
  EXPECT_EQ(CoverSurface(no_map, options_).status().code(), absl::StatusCode::kInvalidArgument);
  OfflinePlanProblem no_normals = problem_;
  no_normals.surface.normals.pop_back();
  auto status = CoverSurface(no_normals, options_).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("normal"), std::string::npos) << status;
  OfflinePlannerOptions bad = options_;
  bad.min_pair_baseline_m = -1;
  status = CoverSurface(problem_, bad).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(status.message().find("min_pair_baseline_m"), std::string::npos) << status;
  // Nothing to cover is an empty cover, not an error.
  OfflinePlanProblem empty = problem_;
  empty.surface = PointCloud3f();
  auto cover = CoverSurface(empty, options_);
  ASSERT_TRUE(cover.ok()) << cover.status();
  EXPECT_TRUE(cover->views.empty());
}

}  // namespace
}  // namespace predrecon::planner
