// Tests of client/offline_plan (issue 17): the offline plan of the box house
// flown in the simulator, its views and tour, determinism, and clear errors.
#include "client/offline_plan.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

#include <gtest/gtest.h>

#include "client/mission.h"
#include "client/sim_platform.h"
#include "client/services.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "sim/building_generator.h"

namespace predrecon::client {
namespace {

sim::Scene BoxHouse() {
  auto scene = sim::BuiltInScene("box_house");
  EXPECT_TRUE(scene.ok()) << scene.status();
  return *scene;
}

v1::MissionConfig BoxConfig(const sim::Scene& scene) {
  v1::MissionConfig config = DefaultMissionConfig();
  config.mutable_capture_camera()->set_pitch_rad(-17.0 * M_PI / 180.0);  // predrecon-fly's default
  return MissionConfigForScene(scene, config, 8.0);
}

// One plan of the box house, shared by the tests (planning takes about a second).
const v1::CoveragePlan& BoxPlan() {
  static const v1::CoveragePlan* plan = [] {
    const sim::Scene scene = BoxHouse();
    auto planned = PlanOfflineForScene(scene, BoxConfig(scene), OfflineFlightOptions{});
    EXPECT_TRUE(planned.ok()) << planned.status();
    return new v1::CoveragePlan(planned.ok() ? *planned : v1::CoveragePlan());
  }();
  return *plan;
}

TEST(OfflinePlanTest, TheBoxHousePlanCoversItWhenFlown) {
  const sim::Scene scene = BoxHouse();
  const v1::CoveragePlan& plan = BoxPlan();
  ASSERT_GT(plan.views_size(), 0);
  const std::string dir = ::testing::TempDir() + "/offline_plan_test_flight";
  std::filesystem::remove_all(dir);
  const std::string path = dir + ".textproto";
  ASSERT_TRUE(WriteCoveragePlan(plan, path).ok());
  auto read = ReadCoveragePlan(path);
  ASSERT_TRUE(read.ok()) << read.status();

  MissionOptions o;
  o.config = read->config();
  o.config.mutable_depth_camera()->set_width_px(160);  // mapping only feeds the safety monitor here: keep it cheap
  o.plan = read->trajectory();
  o.start_pose = FromProto(read->start());
  o.prior = PriorSource::kObservedMap;
  o.out_dir = dir;
  o.capture.width_px = 160;
  o.capture.height_px = 90;
  o.capture.write_images = false;
  o.record = false;
  o.write_pictures = false;
  o.max_flight_time_s = 1000;
  o.progress_period_s = 0;
  auto services = MissionServices::Connect(ServiceOptions{});
  ASSERT_TRUE(services.ok()) << services.status();
  auto result = RunMission(scene, o, services->get());
  ASSERT_TRUE(result.ok()) << result.status();
  std::cout << "box house offline plan: " << plan.views_size() << " views, " << plan.stats().path_length_m()
            << " m planned; flown " << result->path_length_m << " m, coverage " << result->coverage << ", "
            << result->collisions << " collisions, " << result->safety_stops << " safety stops" << std::endl;
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_EQ(result->planning_cycles, 0);  // nothing planned online
  EXPECT_GE(result->coverage, 0.98);
  EXPECT_EQ(result->collisions, 0);
  EXPECT_EQ(result->safety_stops, 0);
  EXPECT_NEAR(result->path_length_m, plan.stats().path_length_m(), 0.1 * plan.stats().path_length_m());

  // The re-flight after a first flight cut short: the map of the whole flight,
  // but only the first third of its images.
  const std::string first = dir + "_cut";
  std::filesystem::create_directories(first);
  std::filesystem::copy_file(dir + "/map.ply", first + "/map.ply", std::filesystem::copy_options::overwrite_existing);
  {
    std::ifstream in(dir + "/manifest.csv");
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    ASSERT_GT(lines.size(), 30u);
    std::ofstream cut(first + "/manifest.csv");
    for (size_t k = 0; k < 1 + (lines.size() - 1) / 3; ++k) cut << lines[k] << "\n";
  }
  auto reflight = PlanReflight(first, read->config(), OfflineFlightOptions{});
  ASSERT_TRUE(reflight.ok()) << reflight.status();
  const v1::CoveragePlanStats& st = reflight->stats();
  std::cout << "re-flight: first flight " << st.prior_covered_share() << ", expected after " << st.expected_covered_share()
            << ", " << reflight->views_size() << " views, " << st.path_length_m() << " m" << std::endl;
  EXPECT_LT(st.prior_covered_share(), 0.9);
  EXPECT_GT(st.target_samples(), 0u);
  EXPECT_GT(reflight->views_size(), 0);
  EXPECT_GE(st.expected_covered_share(), st.prior_covered_share() + 0.1);
}

TEST(OfflinePlanTest, EveryViewIsAdmissibleAndVisitedOnce) {
  const sim::Scene scene = BoxHouse();
  const v1::MissionConfig config = BoxConfig(scene);
  const v1::CoveragePlan& plan = BoxPlan();
  ASSERT_GT(plan.views_size(), 0);
  const Bounds3d flight = FromProto(config.flight_bounds());
  const Bounds3d target = FromProto(config.target_bounds());
  std::vector<Eigen::Vector3d> samples;
  const auto& p = plan.trajectory().sample_positions_m();
  for (int k = 0; k + 2 < p.size(); k += 3) samples.emplace_back(p[k], p[k + 1], p[k + 2]);
  std::set<std::tuple<int, int, int>> distinct;
  for (const v1::PlannedView& v : plan.views()) {
    for (const v1::Vec3& end : {v.pair_start_m(), v.pair_end_m()}) {
      const Eigen::Vector3d e = FromProto(end);
      EXPECT_TRUE(flight.contains(e)) << e.transpose();
      EXPECT_GE(e.z(), config.ground_height_m() + config.min_height_m());
      // Clear of the building: outside its bounds grown by the planner's clearance
      // (the box house fills its bounds, so this is a clearance test).
      EXPECT_GT(target.exteriorDistance(e), 0.7) << e.transpose();
    }
    // The trajectory passes through the view's segment: both ends are sampled points of it.
    for (const v1::Vec3& end : {v.pair_start_m(), v.pair_end_m()}) {
      double nearest = 1e9;
      for (const Eigen::Vector3d& s : samples) nearest = std::min(nearest, (s - FromProto(end)).norm());
      EXPECT_LT(nearest, 0.05);
    }
    const Eigen::Vector3d m = FromProto(v.pose().position_m());
    distinct.insert({static_cast<int>(std::lround(m.x() * 10)), static_cast<int>(std::lround(m.y() * 10)),
                     static_cast<int>(std::lround(m.z() * 10))});
  }
  EXPECT_EQ(static_cast<int>(distinct.size()), plan.views_size()) << "a view is visited twice";
  // The whole trajectory keeps clear of the building and within the limits.
  const double v_max = config.limits().max_velocity_mps();
  const auto& vel = plan.trajectory().sample_velocities_mps();
  for (size_t k = 0; k < samples.size(); ++k) {
    EXPECT_GT(target.exteriorDistance(samples[k]), 0.4) << "sample " << k << ": " << samples[k].transpose();
    EXPECT_LE(Eigen::Vector3d(vel[3 * k], vel[3 * k + 1], vel[3 * k + 2]).norm(), v_max + 1e-6);
  }
  EXPECT_NEAR(FromProto(plan.start().position_m()).z(), config.ground_height_m() + 0.3, 1e-9);
  EXPECT_GE(plan.stats().flown_covered_samples(), 0.98 * plan.stats().target_samples());
}

// The refinement (views moved onto the tour's way, judged by the images along
// the legs) shortens the box house's plan and keeps its flown coverage.
TEST(OfflinePlanTest, TheRefinementShortensThePlanAndKeepsItsCoverage) {
  const sim::Scene scene = BoxHouse();
  OfflineFlightOptions unrefined;
  unrefined.planner.refine_rounds = 0;
  auto before = PlanOfflineForScene(scene, BoxConfig(scene), unrefined);
  ASSERT_TRUE(before.ok()) << before.status();
  const v1::CoveragePlan& after = BoxPlan();
  std::cout << "box house: unrefined " << before->stats().path_length_m() << " m, "
            << before->stats().flown_covered_samples() << " samples flown; refined "
            << after.stats().path_length_m() << " m, " << after.stats().flown_covered_samples() << " of "
            << after.stats().target_samples() << "\n";
  EXPECT_LT(after.stats().path_length_m(), 0.95 * before->stats().path_length_m());
  EXPECT_GE(after.stats().flown_covered_samples(),
            before->stats().flown_covered_samples() - 0.005 * after.stats().target_samples());
}

TEST(OfflinePlanTest, TheSameInputGivesTheSamePlan) {
  const sim::Scene scene = BoxHouse();
  OfflineFlightOptions one_thread;
  one_thread.planner.threads = 1;
  auto again = PlanOfflineForScene(scene, BoxConfig(scene), one_thread);
  ASSERT_TRUE(again.ok()) << again.status();
  v1::CoveragePlan a = BoxPlan(), b = *again;
  a.mutable_stats()->clear_planning_s();
  b.mutable_stats()->clear_planning_s();
  EXPECT_EQ(a.SerializeAsString(), b.SerializeAsString());
}

TEST(OfflinePlanTest, BadInputIsAClearError) {
  const sim::Scene scene = BoxHouse();
  OfflineFlightOptions bad;
  bad.map_resolution_m = 0.0;
  auto planned = PlanOfflineForScene(scene, BoxConfig(scene), bad);
  EXPECT_EQ(planned.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(planned.status().message().find("map_resolution_m"), std::string::npos) << planned.status();

  OfflineFlightOptions no_distances;
  no_distances.planner.view_distances_m.clear();
  planned = PlanOfflineForScene(scene, BoxConfig(scene), no_distances);
  EXPECT_EQ(planned.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(planned.status().message().find("view_distances_m"), std::string::npos) << planned.status();

  OfflineFlightOptions no_proposals;
  no_proposals.planner.refine_proposals = 0;
  planned = PlanOfflineForScene(scene, BoxConfig(scene), no_proposals);
  EXPECT_EQ(planned.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(planned.status().message().find("refine_proposals"), std::string::npos) << planned.status();

  // Flight bounds that leave no room round the building: no admissible view.
  v1::MissionConfig tight = BoxConfig(scene);
  *tight.mutable_flight_bounds() = tight.target_bounds();
  tight.mutable_flight_bounds()->mutable_max_m()->set_z(tight.target_bounds().max_m().z() + 0.5);
  OfflineFlightOptions options;
  options.start_standoff_m = 0.2;
  planned = PlanOfflineForScene(scene, tight, options);
  EXPECT_FALSE(planned.ok());

  // A time budget too small to plan in: an error, not a worse plan.
  OfflineFlightOptions hurried;
  hurried.time_budget_s = 1e-6;
  planned = PlanOfflineForScene(scene, BoxConfig(scene), hurried);
  EXPECT_EQ(planned.status().code(), absl::StatusCode::kDeadlineExceeded) << planned.status();

  // Files: missing, and not a plan.
  EXPECT_EQ(ReadCoveragePlan("/nonexistent/plan.textproto").status().code(), absl::StatusCode::kNotFound);
  const std::string junk = ::testing::TempDir() + "/offline_plan_test_junk.textproto";
  { std::ofstream(junk) << "views { pose { yaw_rad: \"north\" } }"; }
  auto read = ReadCoveragePlan(junk);
  EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(read.status().message().find(junk), std::string::npos);
  // A mission folder without map.ply for a re-flight.
  EXPECT_FALSE(PlanReflight("/nonexistent/mission", BoxConfig(scene), OfflineFlightOptions{}).ok());
}

}  // namespace
}  // namespace predrecon::client
