// The whole planner on a simulated map of the box house: a few depth frames
// from one side, the ground truth as a (perfect) prediction.
#include "planner_service/hierarchical_planner.h"

#include <atomic>
#include <iostream>
#include <regex>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "core/depth_integrator.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "tests/support/sanitizers.h"

namespace predrecon::planner {
namespace {

// A plan's deadline: `seconds` here, longer under a sanitizer.
StopCondition Budget(int seconds) {
  return StopCondition::WithTimeout(absl::Seconds(seconds * ::predrecon::testing::kSanitizerSlowdown));
}

class HierarchicalPlannerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto scene = sim::BuiltInScene("box_house");
    ASSERT_TRUE(scene.ok());
    auto renderer = sim::Renderer::Create(*scene);
    ASSERT_TRUE(renderer.ok());
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(-10, -10, 0), Eigen::Vector3d(10, 10, 8));
    auto map = VoxelMap::Create(o);
    ASSERT_TRUE(map.ok());
    DepthIntegrator integrator;
    const PinholeCamera camera = PinholeCamera::FromFov(160, 120, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
    for (int i = 0; i < 4; ++i) {  // a short stretch on the -y side, facing the house
      Pose4 pose;
      pose.position_m = {-1.5 + 1.0 * i, -7.0, 2.5};
      pose.yaw_rad = M_PI / 2;
      auto frame = renderer->RenderDepth(camera, CameraPoseInWorld(pose));
      ASSERT_TRUE(frame.ok());
      for (int k = 0; k < 3; ++k) ASSERT_TRUE(integrator.Integrate(*frame, &*map).ok());
    }
    input_.map = map->ToSnapshotContent();
    sim::SurfaceSamplingOptions s;
    s.count = 4000;
    auto truth = sim::SampleExteriorSurface(*renderer, scene->target, s);
    ASSERT_TRUE(truth.ok());
    input_.predicted_surface = *truth;
    input_.drone_id = "d1";
    input_.pose.position_m = {0.5, -7.0, 2.5};
    input_.pose.yaw_rad = M_PI / 2;
    input_.config = DefaultMissionConfig();
    *input_.config.mutable_target_bounds() = ToProtoBounds(scene->target_bounds);
    auto* fb = input_.config.mutable_flight_bounds();
    fb->mutable_min_m()->set_x(-10), fb->mutable_min_m()->set_y(-10), fb->mutable_min_m()->set_z(0);
    fb->mutable_max_m()->set_x(10), fb->mutable_max_m()->set_y(10), fb->mutable_max_m()->set_z(8);
    input_.mode = v1::PLAN_MODE_COVERAGE;
  }
  static v1::Bounds ToProtoBounds(const Bounds3d& b) {
    v1::Bounds out;
    out.mutable_min_m()->set_x(b.min().x()), out.mutable_min_m()->set_y(b.min().y()), out.mutable_min_m()->set_z(b.min().z());
    out.mutable_max_m()->set_x(b.max().x()), out.mutable_max_m()->set_y(b.max().y()), out.mutable_max_m()->set_z(b.max().z());
    return out;
  }
  // A planner without the per-drone cache: every plan from its request alone.
  static std::unique_ptr<Planner> UncachedPlanner() {
    HierarchicalPlannerOptions options;
    options.cache_drones = 0;
    return MakeHierarchicalPlanner(options);
  }
  PlanInput input_;
};

TEST_F(HierarchicalPlannerTest, PlansATourAroundTheHouseAndALocalPathToTheFirstView) {
  auto planner = MakeHierarchicalPlanner();
  auto plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  EXPECT_GT(plan->uncovered().predicted_points(), 1000u);  // the unseen sides and the roof
  EXPECT_GE(plan->clusters_size(), 5);
  ASSERT_GE(plan->global_viewpoints_size(), 5);
  EXPECT_EQ(plan->global_tour_size(), plan->global_viewpoints_size());
  // Viewpoints outside the house (its bounds grown by the safety margin, less
  // one voxel: the internal space is a 0.1 m grid), all around it.
  int sides[4] = {0, 0, 0, 0};
  for (const auto& v : plan->global_viewpoints()) {
    const Eigen::Vector3d p(v.pose().position_m().x(), v.pose().position_m().y(), v.pose().position_m().z());
    const bool inside = std::abs(p.x()) < 3.15 + 0.4 && std::abs(p.y()) < 2.6 + 0.4 && p.z() < 4.9 + 0.4;
    EXPECT_FALSE(inside) << p.transpose() << " cluster " << v.cluster_id() << " at " << plan->clusters(v.cluster_id()).centroid_m().ShortDebugString() << " n " << plan->clusters(v.cluster_id()).normal().ShortDebugString();
    sides[(p.x() > 0) * 2 + (p.y() > 0)]++;
    EXPECT_GT(v.visibility_ratio(), 0.0);
  }
  for (int s : sides) EXPECT_GT(s, 0);
  ASSERT_GE(plan->local_path_size(), 2);
  // The local path ends at the tour's first target, or (when no trajectory
  // reaches it) at one of the next two, and the message says so.
  int target = -1;
  for (int k = 0; k < std::min(3, plan->global_tour_size()); ++k) {
    const auto& view = plan->global_viewpoints(plan->global_tour(k)).pose();
    if (plan->local_path(plan->local_path_size() - 1).pose().position_m().x() == view.position_m().x()) target = k;
  }
  ASSERT_GE(target, 0);
  if (target > 0) {
    EXPECT_THAT(plan->message(), ::testing::HasSubstr("to tour target"));
  }
  const auto& nbv = plan->global_viewpoints(plan->global_tour(target)).pose();
  EXPECT_GT(plan->timings().map_sync_ms(), 0);  // the map and ESDF built from the snapshot
  EXPECT_GT(plan->timings().viewpoints_ms(), 0);
  // A trajectory to the next best view within the limits.
  const v1::Trajectory& traj = plan->trajectory();
  EXPECT_GT(traj.duration_s(), 0);
  EXPECT_EQ(traj.degree(), 3u);
  EXPECT_EQ(traj.control_points_m_size() % 3, 0);
  ASSERT_GT(traj.sample_yaws_rad_size(), 3);
  for (int k = 0; k < traj.sample_yaws_rad_size(); ++k) {
    const Eigen::Vector3d v(traj.sample_velocities_mps(3 * k), traj.sample_velocities_mps(3 * k + 1),
                            traj.sample_velocities_mps(3 * k + 2));
    EXPECT_LE(v.norm(), 0.85 * 1.011);
  }
  const int last = traj.sample_yaws_rad_size() - 1;
  EXPECT_NEAR(traj.sample_positions_m(3 * last), nbv.position_m().x(), 0.05);
  EXPECT_NEAR(traj.sample_positions_m(3 * last + 1), nbv.position_m().y(), 0.05);
  EXPECT_GT(plan->timings().trajectory_ms(), 0);
}

// PlannerParams.enable_set_cover_views: the views of the surface chosen
// together by a set cover need fewer viewpoints than one per cluster; the
// local path ends with the first view's pair (two poses at one yaw, 1 m or
// more apart, so the map counts two views), and the next plan keeps the cover.
TEST_F(HierarchicalPlannerTest, SetCoverViewsNeedFewerViewpointsAndHoldFromPlanToPlan) {
  input_.params.set_enable_frontier_in_coverage(false);  // the surface alone: every target a view of it
  auto planner = UncachedPlanner();
  auto per_cluster = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(per_cluster.ok()) << per_cluster.status();
  input_.params.set_enable_set_cover_views(true);
  auto covered = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(covered.ok()) << covered.status();
  EXPECT_EQ(covered->status(), v1::PLAN_STATUS_OK) << covered->message();
  EXPECT_THAT(covered->message(), ::testing::HasSubstr("by set cover"));
  ASSERT_GE(covered->global_viewpoints_size(), 4);
  EXPECT_LT(covered->global_viewpoints_size(), per_cluster->global_viewpoints_size());
  std::cout << "[ info ] " << per_cluster->global_viewpoints_size() << " per-cluster viewpoints, "
            << covered->global_viewpoints_size() << " with the set cover\n";
  const v1::MissionState& state = covered->state();
  ASSERT_GE(state.cover_views_size(), 4);
  EXPECT_LE(state.cover_views_size(), covered->global_viewpoints_size());
  for (const v1::CoverPair& pair : state.cover_views()) {
    const Eigen::Vector3d a = FromProto(pair.start_m()), b = FromProto(pair.end_m());
    EXPECT_GE((a - b).norm(), 1.0);
    EXPECT_NEAR(a.z(), b.z(), 1e-9);
    const bool inside = std::abs(a.x()) < 3.15 + 0.4 && std::abs(a.y()) < 2.6 + 0.4 && a.z() < 4.9 + 0.4;
    EXPECT_FALSE(inside) << a.transpose();
  }
  // The local path ends with a pair of the cover, flown at its yaw.
  ASSERT_GE(covered->local_path_size(), 3) << covered->message();
  const v1::Pose& last = covered->local_path(covered->local_path_size() - 1).pose();
  const v1::Pose& before = covered->local_path(covered->local_path_size() - 2).pose();
  EXPECT_NEAR(last.yaw_rad(), before.yaw_rad(), 1e-9);
  bool a_pair = false;
  for (const v1::CoverPair& pair : state.cover_views()) {
    const Eigen::Vector3d e = FromProto(last.position_m()), f = FromProto(before.position_m());
    const Eigen::Vector3d a = FromProto(pair.start_m()), b = FromProto(pair.end_m());
    a_pair = a_pair || ((e - a).norm() < 1e-6 && (f - b).norm() < 1e-6) || ((e - b).norm() < 1e-6 && (f - a).norm() < 1e-6);
  }
  EXPECT_TRUE(a_pair);
  // The same map again, with the state: the same views in the same order.
  input_.state = state;
  auto again = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(again.ok()) << again.status();
  ASSERT_EQ(again->state().cover_views_size(), state.cover_views_size());
  for (int i = 0; i < state.cover_views_size(); ++i) {
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(again->state().cover_views(i), state.cover_views(i)))
        << i;
  }
}

TEST_F(HierarchicalPlannerTest, ExploresWithoutAPrediction) {
  input_.predicted_surface = PointCloud3f();
  input_.mode = v1::PLAN_MODE_UNSPECIFIED;
  auto plan = MakeHierarchicalPlanner()->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  EXPECT_EQ(plan->uncovered().predicted_points(), 0u);
  EXPECT_GT(plan->global_viewpoints_size(), 0);
}

// A predicted point far outside the map (inside the world limit, so it passes
// validation) is ignored: the plan is the one without it, and says so. At
// x = -1e6 m such a point made Plan outlast a 20 s deadline; issue 15.
TEST_F(HierarchicalPlannerTest, PredictedPointsOutsideTheMapAreIgnored) {
  auto planner = UncachedPlanner();
  auto reference = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(reference.ok()) << reference.status();
  for (float far : {-9.9e3f, 30.0f}) {
    PlanInput in = input_;
    in.predicted_surface.points_m[17].x() = far;
    const absl::Time start = absl::Now();
    auto plan = planner->Plan(in, Budget(60));
    ASSERT_TRUE(plan.ok()) << plan.status();
    EXPECT_LT(absl::Now() - start, absl::Seconds(20 * ::predrecon::testing::kSanitizerSlowdown));
    EXPECT_THAT(plan->message(), ::testing::HasSubstr("1 outside the map ignored"));
    EXPECT_EQ(plan->uncovered().predicted_points() + 1, reference->uncovered().predicted_points());
    EXPECT_EQ(plan->status(), reference->status());
    ASSERT_GT(plan->global_viewpoints_size(), 0);
  }
}

// PlannerParams.min_prediction_confidence: predicted points less confident
// than it are not asked for (the roof here), the plan says how many; without
// the parameter, or with confidences at 1, the plan is the plain one.
TEST_F(HierarchicalPlannerTest, UnconfidentPredictedPointsAreNotAskedFor) {
  auto planner = UncachedPlanner();
  auto reference = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(reference.ok()) << reference.status();
  PlanInput in = input_;
  const float roof_z = 3.0f;
  int roof = 0;
  for (const Eigen::Vector3f& p : in.predicted_surface.points_m) {
    in.predicted_surface.confidence.push_back(p.z() > roof_z ? 0.2f : 0.9f);
    roof += p.z() > roof_z;
  }
  ASSERT_GT(roof, 100);
  auto plain = planner->Plan(in, Budget(60));  // confidences, no threshold
  ASSERT_TRUE(plain.ok()) << plain.status();
  EXPECT_EQ(plain->uncovered().predicted_points(), reference->uncovered().predicted_points());
  in.params.set_min_prediction_confidence(0.5);
  auto plan = planner->Plan(in, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_THAT(plan->message(), ::testing::HasSubstr(absl::StrCat(roof, " predicted points below 0.5 confidence")));
  EXPECT_LT(plan->uncovered().predicted_points(), reference->uncovered().predicted_points());
  EXPECT_GT(plan->uncovered().predicted_points(), 0u);  // the walls are still asked for
  ASSERT_GT(plan->global_viewpoints_size(), 0);
}

// In a mission's tail (60 s of flight without a coverage gain) the predicted
// points below PlannerParams.tail_min_prediction_confidence (0.5 by default)
// are not asked for; 40 s after a gain, or with the parameter at 0, they are.
TEST_F(HierarchicalPlannerTest, UnconfidentPredictedPointsAreLeftOutInTheTail) {
  auto planner = UncachedPlanner();
  PlanInput in = input_;
  for (const Eigen::Vector3f& p : in.predicted_surface.points_m) in.predicted_surface.confidence.push_back(p.z() > 3.0f ? 0.2f : 0.9f);
  in.time_s = 100.0;
  in.state.set_cycle(10);
  // Half the observed surface covered at the last gain: the tail starts 60 s after it.
  in.state.set_best_covered_voxels(100);
  in.state.set_best_observed_voxels(200);
  in.state.set_coverage_gain_time_s(60.0);  // 40 s ago
  auto recent = planner->Plan(in, Budget(60));
  ASSERT_TRUE(recent.ok()) << recent.status();
  EXPECT_THAT(recent->message(), ::testing::Not(::testing::HasSubstr("below 0.5 confidence")));
  in.state.set_coverage_gain_time_s(20.0);  // 80 s ago
  auto tail = planner->Plan(in, Budget(60));
  ASSERT_TRUE(tail.ok()) << tail.status();
  EXPECT_THAT(tail->message(), ::testing::HasSubstr("predicted points below 0.5 confidence"));
  EXPECT_LT(tail->uncovered().predicted_points(), recent->uncovered().predicted_points());
  // The observed surface all but covered (99 %) and at most 3 frontier
  // clusters in the last plan: it starts 30 s after the gain.
  in.state.set_best_covered_voxels(198);
  in.state.set_coverage_gain_time_s(60.0);  // 40 s ago
  in.state.set_frontier_clusters(3);
  auto covered = planner->Plan(in, Budget(60));
  ASSERT_TRUE(covered.ok()) << covered.status();
  EXPECT_THAT(covered->message(), ::testing::HasSubstr("predicted points below 0.5 confidence"));
  EXPECT_EQ(covered->uncovered().predicted_points(), tail->uncovered().predicted_points());
  in.state.set_frontier_clusters(4);  // more of the frontier left: 60 s
  auto frontier_left = planner->Plan(in, Budget(60));
  ASSERT_TRUE(frontier_left.ok()) << frontier_left.status();
  EXPECT_EQ(frontier_left->uncovered().predicted_points(), recent->uncovered().predicted_points());
  in.state.set_frontier_clusters(0);
  in.state.set_coverage_gain_time_s(80.0);  // 20 s ago
  auto soon = planner->Plan(in, Budget(60));
  ASSERT_TRUE(soon.ok()) << soon.status();
  EXPECT_EQ(soon->uncovered().predicted_points(), recent->uncovered().predicted_points());
  in.params.set_tail_min_prediction_confidence(0.0);
  auto off = planner->Plan(in, Budget(60));
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_EQ(off->uncovered().predicted_points(), recent->uncovered().predicted_points());
}

// Each plan says how the per-drone cache served it (PlannerTimings.map_cache,
// counted by the server's metrics): a drone's first request builds the map and
// ESDF, the same snapshot again reuses them, a newer one updates them; without
// a drone id, or with the cache off, there is no cache.
TEST_F(HierarchicalPlannerTest, SaysHowTheDroneCacheServedEachPlan) {
  auto planner = MakeHierarchicalPlanner();  // the default: a per-drone cache
  PlanInput in = input_;
  in.map_crc32 = 0x1234abcd;
  const auto outcome = [&](const PlanInput& request) {
    auto plan = planner->Plan(request, Budget(60));
    EXPECT_TRUE(plan.ok()) << plan.status();
    return plan.ok() ? plan->timings().map_cache() : v1::MAP_CACHE_OUTCOME_UNSPECIFIED;
  };
  EXPECT_EQ(outcome(in), v1::MAP_CACHE_MISS);
  EXPECT_EQ(outcome(in), v1::MAP_CACHE_REUSED);
  in.map.map_version += 1;
  in.map_crc32 += 1;
  EXPECT_EQ(outcome(in), v1::MAP_CACHE_UPDATED);
  PlanInput other_drone = in;
  other_drone.drone_id = "d2";
  EXPECT_EQ(outcome(other_drone), v1::MAP_CACHE_MISS);
  PlanInput anonymous = in;
  anonymous.drone_id.clear();
  EXPECT_EQ(outcome(anonymous), v1::MAP_CACHE_OFF);
  HierarchicalPlannerOptions off;
  off.cache_drones = 0;
  auto uncached = MakeHierarchicalPlanner(off)->Plan(in, Budget(60));
  ASSERT_TRUE(uncached.ok()) << uncached.status();
  EXPECT_EQ(uncached->timings().map_cache(), v1::MAP_CACHE_OFF);
}

// The planner's budgets are counts: the same request gives the same response,
// field for field (timings aside), however loaded the machine is.
TEST_F(HierarchicalPlannerTest, TheSameRequestGivesTheSamePlanUnderLoad) {
  HierarchicalPlannerOptions options;
  options.cache_drones = 0;
  options.threads = 2;
  auto planner = MakeHierarchicalPlanner(options);
  const auto plan_once = [&]() {
    auto plan = planner->Plan(input_, Budget(120));
    EXPECT_TRUE(plan.ok()) << plan.status();
    if (!plan.ok()) return std::string();
    plan->clear_timings();
    return plan->SerializeAsString();
  };
  const std::string reference = plan_once();
  ASSERT_FALSE(reference.empty());
  std::atomic<bool> done{false};
  std::vector<std::thread> load;
  for (int k = 0; k < 3; ++k) {
    load.emplace_back([&done] {
      volatile double x = 1.0;
      while (!done.load(std::memory_order_relaxed)) x = x * 1.0000001 + 1e-9;
    });
  }
  for (int run = 0; run < 3; ++run) EXPECT_EQ(plan_once(), reference) << "run " << run << " under load";
  done = true;
  for (std::thread& t : load) t.join();
}

// A drone in space it has not seen (here: everything within 30 m must be
// known free, and the map has seen only one side) is not held there: the
// planner plans once more without the known-free ball, and says so.
// Look where you fly: where the trajectory crosses space the map has not
// seen, the drone faces the way it moves (its depth camera maps what it flies
// into), never sideways or backwards. The map here saw only the -y side, so
// every route to the other sides crosses unseen space.
TEST_F(HierarchicalPlannerTest, TheDroneFacesWhereItFliesThroughUnseenSpace) {
  HierarchicalPlannerOptions options;
  options.cache_drones = 0;
  auto map = VoxelMap::FromSnapshotContent(input_.map);
  ASSERT_TRUE(map.ok());
  int checked = 0;
  for (const Eigen::Vector3d& start : {Eigen::Vector3d(0.5, -7.0, 2.5), Eigen::Vector3d(-4.0, -6.0, 3.0)}) {
    input_.pose.position_m = start;
    input_.pose.yaw_rad = M_PI / 2;  // facing the house
    auto plan = MakeHierarchicalPlanner(options)->Plan(input_, Budget(120));
    ASSERT_TRUE(plan.ok()) << plan.status();
    ASSERT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
    const v1::Trajectory& t = plan->trajectory();
    for (int k = 0; k < t.sample_yaws_rad_size(); ++k) {
      const Eigen::Vector3d p(t.sample_positions_m(3 * k), t.sample_positions_m(3 * k + 1), t.sample_positions_m(3 * k + 2));
      const Eigen::Vector2d v(t.sample_velocities_mps(3 * k), t.sample_velocities_mps(3 * k + 1));
      if (map->State(p) != VoxelState::kUnknown || v.norm() < 0.3) continue;
      const double off = std::abs(NormalizeAngle(t.sample_yaws_rad(k) - std::atan2(v.y(), v.x())));
      EXPECT_LT(off, M_PI / 2) << "sample " << k << " at " << p.transpose() << ": yaw " << t.sample_yaws_rad(k)
                               << ", moving toward " << std::atan2(v.y(), v.x());
      ++checked;
    }
  }
  EXPECT_GT(checked, 0) << "no trajectory crossed unseen space: the test tests nothing";
}

TEST_F(HierarchicalPlannerTest, ADroneInUnseenSpaceIsNotHeldThere) {
  HierarchicalPlannerOptions options;
  options.cache_drones = 0;
  input_.params.set_known_free_radius_m(30.0);
  // The prediction's targets only: the frontier next to the wall has views in seen space.
  input_.params.set_enable_frontier_in_coverage(false);
  auto plan = MakeHierarchicalPlanner(options)->Plan(input_, Budget(120));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  EXPECT_THAT(plan->message(), ::testing::HasSubstr("unseen space near the drone allowed"));
}

// MissionState round trip: plans that find no trajectory (here: the drone
// flies at 1 m/s straight at the mapped wall, 0.45 m from it: braking at the
// config's 1 m/s^2 takes 0.5 m, so every trajectory enters the wall's S_I) count
// up in the state they return; the third gives up the targets it tried, and
// the next plan leaves their points out.
TEST_F(HierarchicalPlannerTest, TargetsWithoutATrajectoryAreGivenUpAfterThreePlans) {
  auto planner = UncachedPlanner();
  input_.pose.position_m = {0.5, -2.6 - 0.45, 2.5};
  input_.velocity_mps = {0.0, 1.0, 0.0};
  v1::MissionState state;
  for (int plan = 1; plan <= 3; ++plan) {
    input_.state = state;
    auto r = planner->Plan(input_, Budget(120));
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->status(), v1::PLAN_STATUS_NO_PATH) << r->message();
    EXPECT_EQ(r->state().cycle(), static_cast<uint32_t>(plan));
    state = r->state();
    if (plan < 3) {
      EXPECT_EQ(state.target_failures(), static_cast<uint32_t>(plan));
      EXPECT_EQ(state.given_up_size(), 0);
    }
  }
  ASSERT_GE(state.given_up_size(), 1);
  for (const v1::GivenUpRegion& g : state.given_up()) EXPECT_EQ(g.reason(), v1::GIVE_UP_REASON_UNREACHABLE);
  EXPECT_EQ(state.target_failures(), 0u);
  const uint32_t before = planner->Plan(input_, Budget(120))->uncovered().total_points();
  input_.state = state;
  auto after = planner->Plan(input_, Budget(120));
  ASSERT_TRUE(after.ok());
  EXPECT_THAT(after->message(), ::testing::HasSubstr("given up"));
  EXPECT_LT(after->uncovered().total_points(), before);
}

// Coverage mode with nothing left to cover (no prediction; the mapped wall
// seen from four poses): before COMPLETE the planner asks for the frontier
// next to the mapped wall (round its corners, above its top), not the open
// space the camera did not reach.
TEST_F(HierarchicalPlannerTest, TheFrontierNextToTheBuildingComesBeforeComplete) {
  auto planner = UncachedPlanner();
  input_.predicted_surface = PointCloud3f();
  input_.params.set_enable_frontier_in_coverage(false);  // the fallback alone
  input_.params.set_enable_frontier_fallback(false);
  auto without = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(without.ok()) << without.status();
  EXPECT_EQ(without->status(), v1::PLAN_STATUS_COMPLETE) << without->message();
  input_.params.clear_enable_frontier_fallback();
  auto plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  EXPECT_THAT(plan->message(), ::testing::HasSubstr("the frontier next to the building"));
  EXPECT_TRUE(plan->state().target_is_frontier());
  ASSERT_GT(plan->clusters_size(), 0);
  for (const auto& c : plan->clusters()) {  // next to the house (|x| <= 3.15, |y| <= 2.6, z <= 4.9), not far off
    EXPECT_LT(std::abs(c.centroid_m().x()), 3.15 + 1.5) << c.ShortDebugString();
    EXPECT_LT(std::abs(c.centroid_m().y()), 2.6 + 1.5) << c.ShortDebugString();
    EXPECT_LT(c.centroid_m().z(), 4.9 + 1.5) << c.ShortDebugString();
  }
  EXPECT_GT(plan->trajectory().duration_s(), 0);
}


// A prediction that misses part of the building (here: only the wall the
// map has seen is predicted) does not end the coverage there: the frontier
// next to the mapped wall (round its corners, above its top) is asked for in
// the same plans as the surface, and the views of the missed sides come
// from it (procedural seed 11: 48.6 % coverage and the stall rule without it).
TEST_F(HierarchicalPlannerTest, TheFrontierNextToTheBuildingIsAskedForBesideThePrediction) {
  auto planner = UncachedPlanner();
  PointCloud3f seen_side;
  for (std::size_t i = 0; i < input_.predicted_surface.size(); ++i) {
    if (input_.predicted_surface.points_m[i].y() < -2.0f) {
      seen_side.points_m.push_back(input_.predicted_surface.points_m[i]);
      seen_side.normals.push_back(input_.predicted_surface.normals[i]);
    }
  }
  ASSERT_GT(seen_side.size(), 100u);
  input_.predicted_surface = seen_side;
  input_.params.set_enable_frontier_in_coverage(false);
  auto without = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(without.ok()) << without.status();
  EXPECT_THAT(without->message(), ::testing::Not(::testing::HasSubstr("of the frontier next to the building")));
  input_.params.clear_enable_frontier_in_coverage();
  auto with = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(with.ok()) << with.status();
  EXPECT_EQ(with->status(), v1::PLAN_STATUS_OK) << with->message();
  const std::string message = with->message();
  std::smatch m;
  ASSERT_TRUE(std::regex_search(message, m, std::regex("([0-9]+) of the frontier next to the building"))) << message;
  EXPECT_GE(std::stoi(m[1].str()), 1);
  // The count goes on in the mission state (the tail rule reads it), and is 0 without the frontier.
  EXPECT_EQ(with->state().frontier_clusters(), static_cast<uint32_t>(std::stoi(m[1].str())));
  EXPECT_EQ(without->state().frontier_clusters(), 0u);
  EXPECT_GT(with->clusters_size(), without->clusters_size());
  EXPECT_GT(with->uncovered().total_points(), without->uncovered().total_points());
  // The frontier clusters are next to the house (|x| <= 3.15, |y| <= 2.6, z <= 4.9), not in the open.
  for (const auto& c : with->clusters()) {
    EXPECT_LT(std::abs(c.centroid_m().x()), 3.15 + 1.5) << c.ShortDebugString();
    EXPECT_LT(std::abs(c.centroid_m().y()), 2.6 + 1.5) << c.ShortDebugString();
    EXPECT_LT(c.centroid_m().z(), 4.9 + 1.5) << c.ShortDebugString();
  }
}

// The internal space S_I is built from the predicted points the map has not
// seen free: a prediction that fills the free space in front of a wall (the
// SPM filled seed 7004's courtyard, and predicted seed 7005 larger than it
// is) does not make that space internal: the views there stay admissible.
TEST_F(HierarchicalPlannerTest, PredictedPointsInSpaceTheMapHasSeenFreeAreLeftOutOfTheInternalSpace) {
  auto planner = UncachedPlanner();
  auto reference = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(reference.ok()) << reference.status();
  // A block of predicted points between the drone (y = -7) and the front wall (y = -2.6).
  PlanInput in = input_;
  in.predicted_surface.normals.clear();  // one per point or none: the block has none
  int blob = 0;
  for (double x = -2.5; x <= 3.5; x += 0.4)
    for (double y = -6.0; y <= -3.2; y += 0.4)
      for (double z = 0.6; z <= 4.6; z += 0.4, ++blob) in.predicted_surface.points_m.emplace_back(x, y, z);
  auto plan = planner->Plan(in, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  // The block's points the drone's camera saw through are left out of S_I
  // (the rest lie outside the frames, in unseen space).
  const auto left_out = [](const std::string& message) {
    std::smatch m;
    return std::regex_search(message, m, std::regex("S_I without the (\\d+) predicted points")) ? std::stoi(m[1].str())
                                                                                                 : 0;
  };
  // The truth: only samples in the voxels its surface shares with seen air.
  const int truth = left_out(reference->message());
  EXPECT_LT(truth, static_cast<int>(input_.predicted_surface.size()) / 50) << reference->message();
  EXPECT_GT(left_out(plan->message()) - truth, blob / 3) << plan->message();
  EXPECT_LE(left_out(plan->message()) - truth, blob);
}

// Coverage progress is the planner's: 120 s of flight without 0.5 % more
// surface covered or observed than at the last gain end the mission COMPLETE,
// whatever targets are left (a prediction that moves each cycle keeps new
// ones coming); more surface restarts the clock, and a map whose counts fell
// is measured from where they fell to once the fall has lasted 30 s
// (MissionState.recent_coverage), not at once: the counts swing with where
// the drone is, and a swing back up is no gain.
TEST_F(HierarchicalPlannerTest, TwoMinutesWithoutCoverageGainEndTheMission) {
  auto planner = UncachedPlanner();
  input_.time_s = 500.0;
  auto first = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_EQ(first->status(), v1::PLAN_STATUS_OK) << first->message();
  EXPECT_EQ(first->state().coverage_gain_time_s(), 500.0);  // the first plan starts the clock
  const uint32_t covered = first->state().best_covered_voxels(), observed = first->state().best_observed_voxels();
  EXPECT_GT(observed, 0u);
  // The same map 100 s later: no gain, but not long enough.
  input_.state = first->state();
  input_.time_s = 600.0;
  auto later = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(later.ok()) << later.status();
  EXPECT_EQ(later->status(), v1::PLAN_STATUS_OK) << later->message();
  EXPECT_EQ(later->state().coverage_gain_time_s(), 500.0);
  // 120 s after the last gain: COMPLETE, and why, with the frontier fallback left out.
  input_.state = later->state();
  input_.time_s = 620.0;
  auto done = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->status(), v1::PLAN_STATUS_COMPLETE) << done->message();
  EXPECT_THAT(done->message(), ::testing::HasSubstr("no more surface covered or observed in 120 s of flight"));
  EXPECT_THAT(done->message(), ::testing::Not(::testing::HasSubstr("frontier")));
  // Had the map held less at the last gain (a drone that has just seen more), the clock restarts.
  v1::MissionState smaller = later->state();
  smaller.set_best_covered_voxels(covered / 2);
  smaller.set_best_observed_voxels(observed / 2);
  input_.state = smaller;
  auto gained = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(gained.ok()) << gained.status();
  EXPECT_EQ(gained->status(), v1::PLAN_STATUS_OK) << gained->message();
  EXPECT_EQ(gained->state().coverage_gain_time_s(), 620.0);
  EXPECT_EQ(gained->state().best_observed_voxels(), observed);
  // The plans keep their counts of the last 30 s.
  ASSERT_EQ(later->state().recent_coverage_size(), 1);  // the plan at 500 s is more than 30 s before 600 s
  EXPECT_EQ(later->state().recent_coverage(0).time_s(), 600.0);
  EXPECT_EQ(later->state().recent_coverage(0).covered_voxels(), covered);
  // A map whose counts are below the level at the last gain, with a plan of
  // the last 30 s at that level (a swing down): the level stays, no gain ...
  v1::MissionState swing;
  swing.set_best_covered_voxels(covered * 2);
  swing.set_best_observed_voxels(observed * 2);
  swing.set_coverage_gain_time_s(500.0);
  v1::CoverageSample* high = swing.add_recent_coverage();
  high->set_time_s(580.0);
  high->set_covered_voxels(covered * 2);
  high->set_observed_voxels(observed * 2);
  input_.state = swing;
  input_.time_s = 600.0;
  auto swung = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(swung.ok()) << swung.status();
  EXPECT_EQ(swung->state().coverage_gain_time_s(), 500.0);
  EXPECT_EQ(swung->state().best_covered_voxels(), covered * 2);
  EXPECT_EQ(swung->state().best_observed_voxels(), observed * 2);
  // ... and with the last 30 s of plans all lower (a fall that lasted) it is
  // lowered to their highest: from half the map, the map is a gain.
  v1::MissionState fall = swing;
  fall.clear_recent_coverage();
  for (double t : {575.0, 590.0}) {
    v1::CoverageSample* low = fall.add_recent_coverage();
    low->set_time_s(t);
    low->set_covered_voxels(covered / 2);
    low->set_observed_voxels(observed / 2);
  }
  input_.state = fall;
  auto fell = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(fell.ok()) << fell.status();
  EXPECT_EQ(fell->state().coverage_gain_time_s(), 600.0);
  EXPECT_EQ(fell->state().best_covered_voxels(), covered);
  EXPECT_EQ(fell->state().recent_coverage_size(), 3);
}

// The frontier is asked for while its views show more of the building:
// three frontier views reached, or 50 s of flight, without 1 % more mapped
// surface end the mission; a view that showed more does not.
TEST_F(HierarchicalPlannerTest, TheFrontierIsGivenUpWhenItsViewsShowNothingNew) {
  auto planner = UncachedPlanner();
  input_.predicted_surface = PointCloud3f();
  input_.params.set_enable_frontier_in_coverage(false);  // the fallback alone
  v1::MissionState state;
  state.set_has_target(true);
  state.set_target_is_frontier(true);
  *state.mutable_target_view() = ToProto(input_.pose);  // the drone is at its last frontier view
  state.set_frontier_views_without_gain(2);
  state.set_frontier_surface_voxels(1000000);  // far more surface than the map holds: no gain
  input_.state = state;
  auto plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_COMPLETE) << plan->message();
  EXPECT_THAT(plan->message(), ::testing::HasSubstr("showed under 1 % more surface in 3 views"));
  // The same, but the map now holds more surface than at the last gain.
  state.set_frontier_surface_voxels(10);
  input_.state = state;
  plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  EXPECT_EQ(plan->state().frontier_views_without_gain(), 0u);
  EXPECT_GT(plan->state().frontier_surface_voxels(), 10u);
  // No view reached, but 50 s of flight without a gain.
  state.set_has_target(false);
  state.set_frontier_views_without_gain(0);
  state.set_frontier_surface_voxels(1000000);
  state.set_frontier_gain_time_s(40.0);
  input_.state = state;
  input_.time_s = 89.0;
  plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_OK) << plan->message();
  input_.time_s = 90.0;
  plan = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->status(), v1::PLAN_STATUS_COMPLETE) << plan->message();
  EXPECT_THAT(plan->message(), ::testing::HasSubstr("in 0 views reached and 50 s"));
}

// Targets that take turns are given up like one held too long: a target
// that has been the target of 7 plans, not in a row, is given up by its 8th.
TEST_F(HierarchicalPlannerTest, ATargetIsGivenUpAfterEightPlansInAll) {
  auto planner = UncachedPlanner();
  auto first = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_EQ(first->status(), v1::PLAN_STATUS_OK) << first->message();
  ASSERT_EQ(first->state().attempts_size(), 1);
  EXPECT_EQ(first->state().attempts(0).plans(), 1u);
  EXPECT_EQ(first->state().given_up_size(), 0);
  v1::MissionState state;  // no target in a row, but 7 plans of this one before
  v1::TargetAttempts* a = state.add_attempts();
  *a->mutable_centroid_m() = first->state().target_centroid_m();
  a->set_plans(7);
  input_.state = state;
  auto eighth = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(eighth.ok()) << eighth.status();
  ASSERT_EQ(eighth->state().given_up_size(), 1) << eighth->message();
  EXPECT_EQ(eighth->state().given_up(0).reason(), v1::GIVE_UP_REASON_NO_PROGRESS);
  EXPECT_EQ(eighth->state().attempts(0).plans(), 8u);
  EXPECT_FALSE(eighth->state().has_target());
}

// A target view the drone reached is taken: once it has left, the same
// view is not a viewpoint again (it drew drones back to views already flown).
TEST_F(HierarchicalPlannerTest, AViewReachedIsNotAViewpointAgain) {
  auto planner = UncachedPlanner();
  auto first = planner->Plan(input_, Budget(60));
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(first->state().has_target()) << first->message();
  EXPECT_EQ(first->state().views_taken_size(), 0);
  const v1::Pose view = first->state().target_view();
  const auto near_view = [&view](const v1::PlanResponse& plan) {
    int n = 0;
    for (const auto& v : plan.global_viewpoints()) {
      const Pose4 a = FromProto(v.pose()), b = FromProto(view);
      if ((a.position_m - b.position_m).norm() < 0.5 && YawDistance(a.yaw_rad, b.yaw_rad) < 10.0 * M_PI / 180) ++n;
    }
    return n;
  };
  ASSERT_EQ(near_view(*first), 1);  // the target is one of the plan's viewpoints
  // The drone at the view: it is taken.
  PlanInput at_view = input_;
  at_view.pose = FromProto(view);
  at_view.state = first->state();
  auto second = planner->Plan(at_view, Budget(60));
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_EQ(second->state().views_taken_size(), 1) << second->message();
  EXPECT_EQ(second->state().views_taken(0).ShortDebugString(), view.ShortDebugString());
  // Back where it started, with the same map: the view is not asked for again.
  PlanInput back = input_;
  back.state = second->state();
  auto third = planner->Plan(back, Budget(60));
  ASSERT_TRUE(third.ok()) << third.status();
  EXPECT_GT(third->global_viewpoints_size(), 0) << third->message();
  EXPECT_EQ(near_view(*third), 0);
  EXPECT_EQ(third->state().views_taken_size(), 1);  // kept, not taken twice
}

TEST_F(HierarchicalPlannerTest, ThePerDroneCacheGivesTheSamePlans) {
  HierarchicalPlannerOptions no_cache;
  no_cache.cache_drones = 0;
  auto stateless = MakeHierarchicalPlanner(no_cache);
  auto cached = MakeHierarchicalPlanner();
  input_.map_crc32 = 1234;
  auto reference = stateless->Plan(input_, Budget(60));
  ASSERT_TRUE(reference.ok()) << reference.status();
  // The first request fills the cache, the second reuses the map, the ESDF and S_I.
  for (int k = 0; k < 2; ++k) {
    auto plan = cached->Plan(input_, Budget(60));
    ASSERT_TRUE(plan.ok()) << plan.status();
    EXPECT_EQ(plan->status(), reference->status());
    ASSERT_EQ(plan->global_viewpoints_size(), reference->global_viewpoints_size());
    for (int i = 0; i < plan->global_viewpoints_size(); ++i) {
      EXPECT_EQ(plan->global_viewpoints(i).pose().ShortDebugString(),
                reference->global_viewpoints(i).pose().ShortDebugString());
    }
  }
}

TEST_F(HierarchicalPlannerTest, ParallelAndSerialScoringGiveTheSamePlans) {
  HierarchicalPlannerOptions serial;
  serial.cache_drones = 0;
  serial.threads = 1;
  auto reference = MakeHierarchicalPlanner(serial)->Plan(input_, Budget(60));
  ASSERT_TRUE(reference.ok()) << reference.status();
  ASSERT_GT(reference->global_viewpoints_size(), 1);
  for (int threads : {2, 3}) {
    HierarchicalPlannerOptions parallel = serial;
    parallel.threads = threads;
    auto plan = MakeHierarchicalPlanner(parallel)->Plan(input_, Budget(60));
    ASSERT_TRUE(plan.ok()) << plan.status();
    EXPECT_EQ(plan->status(), reference->status());
    // The surface and the frontier (found side by side on 2 threads or more) are the same points.
    EXPECT_EQ(plan->uncovered().ShortDebugString(), reference->uncovered().ShortDebugString());
    ASSERT_EQ(plan->clusters_size(), reference->clusters_size());
    ASSERT_EQ(plan->global_viewpoints_size(), reference->global_viewpoints_size()) << threads << " threads";
    for (int i = 0; i < plan->global_viewpoints_size(); ++i) {
      EXPECT_EQ(plan->global_viewpoints(i).ShortDebugString(), reference->global_viewpoints(i).ShortDebugString());
    }
    // The cost matrix (straight segments on several threads) is the same: so is the tour's first view.
    ASSERT_GT(plan->global_tour_size(), 0);
    EXPECT_EQ(plan->global_tour(0), reference->global_tour(0));
  }
}

TEST_F(HierarchicalPlannerTest, AnExpiredDeadlineComesBackQuickly) {
  const StopCondition expired(absl::Now() - absl::Seconds(1));
  const absl::Time start = absl::Now();
  auto plan = MakeHierarchicalPlanner()->Plan(input_, expired);
  EXPECT_EQ(plan.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_LT(absl::Now() - start, absl::Seconds(5));
}

}  // namespace
}  // namespace predrecon::planner
