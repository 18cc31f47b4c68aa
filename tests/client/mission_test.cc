// End-to-end missions of the flight client over in-process gRPC: the box
// house covered by the real planner; a planner that finds no path; an SPM that
// is not there; the dataset (COLMAP model and manifest) and the recording
// read back; clear errors for unreachable services.
#include "client/mission.h"
#include "client/sim_platform.h"

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

#include <signal.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "client/colmap.h"
#include "client/dataset.h"
#include "eval/oracle_predictor.h"
#include "client/services.h"
#include "core/camera.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "core/recorded_mission.h"
#include "planner_service/drone_cache.h"
#include "planner_service/hierarchical_planner.h"
#include "planner_service/planner_grpc_service.h"
#include "planner_service/planner.h"
#include "server/server.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/scene.h"
#include "spm_service/surface_predictor.h"
#include "tests/support/child_process.h"
#include "tests/support/sanitizers.h"

namespace predrecon::client {
namespace {

using ::testing::HasSubstr;

std::string TempFolder(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/mission_test_" + name;
  std::filesystem::remove_all(dir);
  return dir;
}

sim::Scene BoxHouse() {
  auto scene = sim::BuiltInScene("box_house");
  EXPECT_TRUE(scene.ok()) << scene.status();
  return *scene;
}

// Small and fast: low-resolution cameras, a coarse ground truth.
MissionOptions FastOptions(const sim::Scene& scene, const std::string& out, std::vector<std::string>* log) {
  MissionOptions o;
  v1::MissionConfig config = DefaultMissionConfig();
  auto* depth = config.mutable_depth_camera();
  depth->set_width_px(160);
  depth->set_height_px(120);
  config.mutable_capture_camera()->set_pitch_rad(-0.3);  // as predrecon-fly's default
  o.config = MissionConfigForScene(scene, config, 7.0, 4.0);
  o.out_dir = out;
  o.capture.width_px = 160;
  o.capture.height_px = 90;
  o.coverage.points_per_m2 = 6;
  o.pictures.width_px = 320;
  o.pictures.height_px = 240;
  o.max_flight_time_s = 600;
  o.progress_period_s = 20;
  o.log = [log](const std::string& line) {
    log->push_back(line);
    std::cout << line << std::endl;
  };
  return o;
}

bool Contains(const std::vector<std::string>& log, const std::string& what) {
  for (const auto& line : log)
    if (line.find(what) != std::string::npos) return true;
  return false;
}

google::protobuf::Struct ReadJson(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  google::protobuf::Struct parsed;
  EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(text.str(), &parsed).ok()) << text.str();
  return parsed;
}

// A trajectory from the request's pose, `dx` metres along x in 2 s, sampled.
v1::Trajectory Nudge(const planner::PlanInput& in, double dx) {
  v1::Trajectory t;
  t.set_start_time_s(in.time_s);
  t.set_duration_s(2.0);
  t.set_sample_period_s(0.1);
  for (int k = 0; k <= 20; ++k) {
    const double s = k / 20.0;
    t.add_sample_positions_m(in.pose.position_m.x() + dx * s);
    t.add_sample_positions_m(in.pose.position_m.y());
    t.add_sample_positions_m(in.pose.position_m.z());
    t.add_sample_velocities_mps(k == 20 ? 0.0 : dx / 2.0);
    t.add_sample_velocities_mps(0.0);
    t.add_sample_velocities_mps(0.0);
    t.add_sample_yaws_rad(in.pose.yaw_rad);
  }
  return t;
}

// A scripted planner: NO_PATH for the first `no_path` calls, then `moves`
// short trajectories, then COMPLETE. Records what it was asked.
class ScriptedPlanner : public planner::Planner {
 public:
  ScriptedPlanner(int no_path, int moves) : no_path_(no_path), moves_(moves) {}
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& in, const StopCondition&) override {
    std::lock_guard<std::mutex> lock(mu_);
    const int call = calls_++;
    modes_.push_back(in.mode);
    predicted_points_.push_back(in.predicted_surface.size());
    positions_.push_back(in.pose.position_m);
    times_.push_back(in.time_s);
    v1::PlanResponse r;
    r.mutable_timings()->set_uncovered_ms(1.0);
    if (call < no_path_) {
      r.set_status(v1::PLAN_STATUS_NO_PATH);
      r.set_message("scripted: no admissible viewpoint");
    } else if (call < no_path_ + moves_) {
      r.set_status(v1::PLAN_STATUS_OK);
      *r.mutable_trajectory() = Nudge(in, 0.5);
    } else {
      r.set_status(v1::PLAN_STATUS_COMPLETE);
      r.set_complete(true);
      r.set_message("scripted: done");
    }
    return r;
  }
  int calls() const { return calls_; }
  // What it was asked, read once the mission is over (the lock orders the
  // server thread's writes before the test's reads, for TSan too).
  const std::vector<v1::PlanMode>& modes() { return Locked(modes_); }
  const std::vector<std::size_t>& predicted_points() { return Locked(predicted_points_); }
  const std::vector<Eigen::Vector3d>& positions() { return Locked(positions_); }
  const std::vector<double>& times() { return Locked(times_); }

 private:
  template <typename T>
  const T& Locked(const T& recorded) {
    std::lock_guard<std::mutex> lock(mu_);
    return recorded;
  }
  std::mutex mu_;
  std::vector<v1::PlanMode> modes_;
  std::vector<std::size_t> predicted_points_;
  std::vector<Eigen::Vector3d> positions_;
  std::vector<double> times_;
  const int no_path_, moves_;
  std::atomic<int> calls_{0};
};

// A planner that keeps the drone's map as the real one does (DroneMapState:
// whole snapshots and deltas on the map it holds) but forgets it before every
// third request, as a restarted planner or another replica would. Flies
// `moves` nudges, then COMPLETE.
class ForgetfulPlanner : public planner::Planner {
 public:
  explicit ForgetfulPlanner(int moves) : moves_(moves) {}
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& in, const StopCondition&) override {
    std::lock_guard<std::mutex> lock(mu_);
    const int call = calls_++;
    if (call % 3 == 2) state_ = std::make_unique<planner::DroneMapState>();
    deltas_ += in.map.base.has_value();
    if (absl::Status s = state_->Sync(in.map, in.map_crc32, EsdfOptions()); !s.ok()) {
      ++refused_;
      last_refused_ = in.request_id;
      return s;
    }
    if (!in.map.base && in.request_id == last_refused_) ++whole_after_refusal_;
    occupied_.push_back(state_->map().occupied_count());
    v1::PlanResponse r;
    if (moves_-- > 0) {
      r.set_status(v1::PLAN_STATUS_OK);
      *r.mutable_trajectory() = Nudge(in, 0.5);
    } else {
      r.set_status(v1::PLAN_STATUS_COMPLETE);
      r.set_complete(true);
    }
    return r;
  }
  int deltas() { return Locked(deltas_); }
  int refused() { return Locked(refused_); }
  int whole_after_refusal() { return Locked(whole_after_refusal_); }
  std::vector<int64_t> occupied() { return Locked(occupied_); }

 private:
  template <typename T>
  T Locked(const T& value) {
    std::lock_guard<std::mutex> lock(mu_);
    return value;
  }
  std::mutex mu_;
  std::unique_ptr<planner::DroneMapState> state_ = std::make_unique<planner::DroneMapState>();
  int calls_ = 0, moves_, deltas_ = 0, refused_ = 0, whole_after_refusal_ = 0;
  std::string last_refused_;
  std::vector<int64_t> occupied_;
};

// A planner whose first trajectory flies straight through the building (the
// way a plan through unknown space may): at 0.8 m/s from the request's pose
// to the far side of the target. Then COMPLETE.
class IntoTheBuildingPlanner : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& in, const StopCondition&) override {
    v1::PlanResponse r;
    if (calls_++ > 0) {
      r.set_status(v1::PLAN_STATUS_COMPLETE);
      r.set_complete(true);
      return r;
    }
    const Bounds3d target = FromProto(in.config.target_bounds());
    const Eigen::Vector3d from = in.pose.position_m;
    Eigen::Vector3d to = target.center() + (target.center() - from).normalized() * 2.0;
    to.z() = from.z();
    const double duration = (to - from).norm() / 0.8;
    const int n = static_cast<int>(duration / 0.1);
    v1::Trajectory& t = *r.mutable_trajectory();
    t.set_start_time_s(in.time_s);
    t.set_duration_s(n * 0.1);
    t.set_sample_period_s(0.1);
    const Eigen::Vector3d v = (to - from) / duration;
    for (int k = 0; k <= n; ++k) {
      const Eigen::Vector3d p = from + v * (0.1 * k);
      for (int a = 0; a < 3; ++a) t.add_sample_positions_m(p[a]);
      for (int a = 0; a < 3; ++a) t.add_sample_velocities_mps(k == n ? 0.0 : v[a]);
      t.add_sample_yaws_rad(in.pose.yaw_rad);
    }
    r.set_status(v1::PLAN_STATUS_OK);
    return r;
  }
  std::atomic<int> calls_{0};
};

// A planner that keeps a MissionState: NO_PATH for 6 calls (giving up a
// region on the 3rd and 6th), a short move, then COMPLETE. Records the states
// it was sent and returned.
class StatefulPlanner : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& in, const StopCondition&) override {
    std::lock_guard<std::mutex> lock(mu_);
    states_.push_back(in.state);
    positions_.push_back(in.pose.position_m);
    v1::PlanResponse r;
    *r.mutable_state() = in.state;
    r.mutable_state()->set_cycle(in.state.cycle() + 1);
    const int call = static_cast<int>(states_.size()) - 1;
    if (call == 2 || call == 5) {
      v1::GivenUpRegion* g = r.mutable_state()->add_given_up();
      g->mutable_centroid_m()->set_x(call);
      g->set_radius_m(1.0);
      g->set_reason(call == 2 ? v1::GIVE_UP_REASON_UNREACHABLE : v1::GIVE_UP_REASON_NO_VIEWPOINT);
      g->set_points(10);
    }
    if (call < 6) {
      r.set_status(v1::PLAN_STATUS_NO_PATH);
    } else if (call == 6) {
      r.set_status(v1::PLAN_STATUS_OK);
      *r.mutable_trajectory() = Nudge(in, 0.5);
    } else {
      r.set_status(v1::PLAN_STATUS_COMPLETE);
      r.set_complete(true);
    }
    returned_.push_back(r.state());
    return r;
  }
  // What it was asked and answered, read once the mission is over (the lock
  // orders the server thread's writes before the test's reads).
  const std::vector<v1::MissionState>& states() { return Locked(states_); }
  const std::vector<v1::MissionState>& returned() { return Locked(returned_); }
  const std::vector<Eigen::Vector3d>& positions() { return Locked(positions_); }

 private:
  template <typename T>
  const T& Locked(const T& recorded) {
    std::lock_guard<std::mutex> lock(mu_);
    return recorded;
  }
  std::mutex mu_;
  std::vector<v1::MissionState> states_, returned_;
  std::vector<Eigen::Vector3d> positions_;
};

// A predictor that is still loading.
class LoadingPredictor : public spm::SurfacePredictor {
 public:
  absl::StatusOr<spm::Prediction> Predict(const spm::PredictionInput&, const StopCondition&) override {
    ++calls_;
    return absl::UnavailableError("model still loading");
  }
  absl::StatusOr<spm::ModelDescription> Describe() const override { return absl::UnavailableError("loading"); }
  std::atomic<int> calls_{0};
};

// The scene's exterior surface, `count` samples: the ground truth standing in for the SPM.
PointCloud3f TrueSurface(const sim::Scene& scene, int count) {
  auto world = sim::Renderer::Create(scene);
  EXPECT_TRUE(world.ok()) << world.status();
  if (!world.ok()) return {};
  sim::SurfaceSamplingOptions sampling;
  sampling.count = count;
  auto truth = sim::SampleExteriorSurface(*world, scene.target, sampling);
  EXPECT_TRUE(truth.ok()) << truth.status();
  return truth.ok() ? *std::move(truth) : PointCloud3f();
}

// One mission with these embedded implementations (null: the server's default).
absl::StatusOr<MissionResult> FlyWith(const sim::Scene& scene, const MissionOptions& o, planner::Planner* planner,
                                      spm::SurfacePredictor* predictor) {
  ServiceOptions s;
  s.planner = planner;
  s.predictor = predictor;
  auto services = MissionServices::Connect(s);
  if (!services.ok()) return services.status();
  return RunMission(scene, o, services->get());
}

TEST(MissionTest, DefaultOptionsValidateWithASceneConfig) {
  const sim::Scene scene = BoxHouse();
  MissionOptions o;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);  // no bounds yet
  o.config = MissionConfigForScene(scene, DefaultMissionConfig());
  EXPECT_TRUE(o.Validate().ok()) << o.Validate();
  o.replan_period_s = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("replan_period_s"));
}

TEST(MissionTest, UnreachablePlannerIsAClearError) {
  ServiceOptions s;
  s.planner_address = "127.0.0.1:1";
  s.connect_timeout = absl::Milliseconds(500);
  auto services = MissionServices::Connect(s);
  ASSERT_FALSE(services.ok());
  EXPECT_EQ(services.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(services.status().message()), HasSubstr("planner service at 127.0.0.1:1 is unreachable"));
}

// The real hierarchical planner over in-process gRPC, with the ground truth
// standing in for the SPM (no trained network ships yet; with the server's
// default SPM the mission explores, see ExploresWhenTheSpmIsNotThere).
TEST(MissionTest, CoversTheBoxHouseEndToEnd) {
  const sim::Scene scene = BoxHouse();
  const std::string out = TempFolder("e2e");
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, out, &log);
  o.depth_period_s = 0.4;
  o.max_flight_time_s = 300;
  // The stall rule is only a budget: the planner ends the mission. Its
  // frontier fallback may fly 50 s without a gain before it does.
  o.max_stall_s = 120;
  const PointCloud3f truth = TrueSurface(scene, 8192);
  ASSERT_FALSE(truth.empty());
  eval::OraclePredictor predictor(truth);
  ServiceOptions s;
  s.predictor = &predictor;
  auto services = MissionServices::Connect(s);
  ASSERT_TRUE(services.ok()) << services.status();
  const absl::Time start = absl::Now();
  auto result = RunMission(scene, o, services->get());
  ASSERT_TRUE(result.ok()) << result.status();
  std::cout << "box house: " << result->stop_reason << ", coverage " << result->coverage << ", path "
            << result->path_length_m << " m, " << result->images << " images, " << result->planning_cycles
            << " cycles, wall " << absl::ToDoubleSeconds(absl::Now() - start) << " s" << std::endl;
  // The mission ends by itself: the planner says complete (what it could not
  // cover it gives up on, with reasons), without a collision.
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_GE(result->coverage, 0.95);  // 0.990 measured (the frontier fallback; 0.893 before it; the same on every run)
  EXPECT_EQ(result->collisions, 0);
  EXPECT_EQ(result->mode, "coverage");
  EXPECT_TRUE(Contains(log, "coverage"));  // progress lines

  // The report.
  const google::protobuf::Struct report = ReadJson(out + "/report.json");
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  const auto& f = report.fields();
  for (const char* key : {"path_length_m", "flight_time_s", "images", "planning_cycles", "coverage", "collisions",
                          "compute_ms", "coverage_details"}) {
    EXPECT_TRUE(f.contains(key)) << key;
  }
  EXPECT_NEAR(f.at("path_length_m").number_value(), result->path_length_m, 1e-3);
  EXPECT_EQ(f.at("images").number_value(), result->images);
  const auto& compute = f.at("compute_ms").struct_value().fields();
  for (const char* stage : {"plan_rpc", "planner_total", "planner_viewpoints", "spm_rpc", "integrate"}) {
    ASSERT_TRUE(compute.contains(stage)) << stage;
    EXPECT_TRUE(compute.at(stage).struct_value().fields().contains("p95")) << stage;
  }
  // The other outputs.
  for (const char* file : {"trajectory.csv", "map.ply", "manifest.csv", "colmap/cameras.txt", "colmap/images.txt",
                           "colmap/points3D.txt", "mission.prmission", "pictures/path_top.png",
                           "pictures/path_side.png", "pictures/path_oblique.png", "pictures/coverage_top.png",
                           "pictures/coverage_front.png", "pictures/coverage_back.png", "images/000001.png"}) {
    EXPECT_TRUE(std::filesystem::exists(out + "/" + file)) << file;
  }

  // The COLMAP model parses back and matches the manifest and the images.
  auto model = ReadColmapText(out + "/colmap");
  ASSERT_TRUE(model.ok()) << model.status();
  auto manifest = ReadManifest(out + "/manifest.csv");
  ASSERT_TRUE(manifest.ok()) << manifest.status();
  ASSERT_EQ(model->images.size(), static_cast<std::size_t>(result->images));
  ASSERT_EQ(manifest->size(), model->images.size());
  ASSERT_EQ(model->cameras.size(), 1u);
  EXPECT_EQ(model->cameras[0].width_px, 160);
  EXPECT_EQ(model->cameras[0].height_px, 90);
  for (std::size_t i = 0; i < manifest->size(); ++i) {
    const ManifestRow& row = (*manifest)[i];
    const ColmapImage& im = model->images[i];
    EXPECT_EQ(im.name, row.name);
    EXPECT_TRUE(std::filesystem::exists(out + "/images/" + im.name)) << im.name;
    const Eigen::Isometry3d T = im.T_W_C();
    EXPECT_LT((T.translation() - row.camera_center_m).norm(), 1e-5) << im.name;
    EXPECT_LT((T.translation() - row.pose.position_m).norm(), 1e-5) << im.name;  // camera at the body origin
    const Eigen::Isometry3d expected = CameraPoseInWorld(row.pose, -0.3);
    EXPECT_LT((T.linear() - expected.linear()).norm(), 1e-6) << im.name;
    EXPECT_LT(std::abs(Eigen::Quaterniond(T.linear()).angularDistance(row.q_W_C)), 1e-6) << im.name;
    if (i > 0) {
      EXPECT_GT(row.time_s, (*manifest)[i - 1].time_s);
    }
  }
  // Every planning request is in the recording.
  auto reader = RecordedMissionReader::Open(out + "/mission.prmission");
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_EQ((*reader)->header().scene(), "box_house");
  v1::RecordedPlanningCycle cycle;
  int cycles = 0;
  while (true) {
    auto more = (*reader)->Next(&cycle);
    ASSERT_TRUE(more.ok()) << more.status();
    if (!*more) break;
    EXPECT_EQ(cycle.cycle(), static_cast<uint64_t>(cycles));
    EXPECT_GT(cycle.plan_request().map().payload().size(), 0u);
    EXPECT_EQ(cycle.plan_request().mode(), v1::PLAN_MODE_COVERAGE);
    EXPECT_GT(cycle.predict_response().predicted_surface().xyz_f32le().size(), 0u);
    EXPECT_NEAR(cycle.plan_request().pose().position_m().x(), cycle.true_pose().position_m().x(), 1e-9);
    EXPECT_NEAR(cycle.plan_request().time_s(), cycle.time_s(), 1e-9);
    EXPECT_GT(cycle.plan_latency_ms(), 0.0);
    ++cycles;
  }
  EXPECT_EQ(cycles, result->planning_cycles);
  // Replayed, the recording gives the plans the mission got: its map deltas
  // on a planner that follows the drone as the mission's did, and the whole
  // maps they stand for on one that starts afresh for every request.
  auto recorded = ReadRecordedMission(out + "/mission.prmission");
  ASSERT_TRUE(recorded.ok()) << recorded.status();
  auto following = planner::MakeHierarchicalPlanner();
  planner::HierarchicalPlannerOptions no_cache;
  no_cache.cache_drones = 0;
  auto afresh = planner::MakeHierarchicalPlanner(no_cache);
  int deltas = 0, replayed = 0;
  const auto without_timings = [](absl::StatusOr<v1::PlanResponse> r) {
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok()) return std::string();
    r->clear_timings();
    return r->SerializeAsString();
  };
  for (std::size_t i = 0; i < recorded->cycles.size() && replayed < 12; ++i) {
    const v1::RecordedPlanningCycle& c = recorded->cycles[i];
    if (!c.has_plan_response()) continue;
    deltas += c.plan_request().map().has_base();
    v1::PlanResponse expected = c.plan_response();
    expected.clear_timings();
    EXPECT_EQ(without_timings(planner::PlanFromRequest(*following, c.plan_request(), {}, StopCondition())),
              expected.SerializeAsString())
        << "cycle " << i;
    v1::PlanRequest whole = c.plan_request();
    *whole.mutable_map() = recorded->WholeMap(i);
    EXPECT_EQ(without_timings(planner::PlanFromRequest(*afresh, whole, {}, StopCondition())), expected.SerializeAsString())
        << "cycle " << i;
    ++replayed;
  }
  EXPECT_GE(deltas, replayed - 1);
  const double wall_s = absl::ToDoubleSeconds(absl::Now() - start);
  EXPECT_LT(wall_s, 600.0) << "far slower than measured (docs/mission.md)";
}

// A planner that finds no path: the drone hovers and replans, and then goes
// on when paths come back; planning time counts as flight time.
TEST(MissionTest, HoversAndReplansWhenThePlannerFindsNoPath) {
  const sim::Scene scene = BoxHouse();
  const std::string out = TempFolder("no_path");
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, out, &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.hover_before_replan_s = 1.0;
  ScriptedPlanner planner(/*no_path=*/4, /*moves=*/2);
  ServiceOptions s;
  s.planner = &planner;
  auto services = MissionServices::Connect(s);
  ASSERT_TRUE(services.ok()) << services.status();
  auto result = RunMission(scene, o, services->get());
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_EQ(planner.calls(), 4 + 2 + 1);
  EXPECT_EQ(result->planning_cycles, 7);
  EXPECT_EQ(result->failed_cycles, 4);
  EXPECT_TRUE(Contains(log, "no trajectory (NO_PATH: scripted: no admissible viewpoint); hovering"));
  // The server's default SPM answers UNIMPLEMENTED: exploration, said once.
  EXPECT_TRUE(Contains(log, "UNIMPLEMENTED"));
  EXPECT_TRUE(Contains(log, "exploration mode"));
  EXPECT_EQ(result->mode, "exploration");
  for (v1::PlanMode mode : planner.modes()) EXPECT_EQ(mode, v1::PLAN_MODE_EXPLORATION);
  EXPECT_TRUE(Contains(log, "a trajectory again after 4 failed cycle(s)"));
  // While hovering the drone stayed put; the replans came at least the hover time apart.
  for (int i = 1; i < 4; ++i) {
    EXPECT_LT((planner.positions()[i] - planner.positions()[0]).norm(), 0.15) << i;
    EXPECT_GE(planner.times()[i] - planner.times()[i - 1], 1.0 - 1e-6) << i;
  }
  // The two nudges moved it along x.
  EXPECT_GT(planner.positions()[6].x() - planner.positions()[4].x(), 0.6);
  EXPECT_EQ(result->collisions, 0);
}

// The planner's server goes down mid-mission and a new one takes its port 3 s
// later: the drone holds its position, the client retries with backoff on the
// wall clock (not counted as failed cycles), and the mission completes. A
// planner that does not come back ends the mission after planner_outage_s,
// hovering. (Issue 15: a restarted server used to cost the mission its 15
// failed cycles within a few wall seconds.)
TEST(MissionTest, APlannerRestartedMidMissionIsWaitedFor) {
  const sim::Scene scene = BoxHouse();
  for (const bool comes_back : {true, false}) {
    std::vector<std::string> log;
    MissionOptions o = FastOptions(scene, TempFolder(comes_back ? "outage" : "outage_forever"), &log);
    o.write_pictures = false;
    o.capture.write_images = false;
    o.planner_outage_s = comes_back ? 30.0 : 2.0;
    o.planner_retry_max_s = 1.0;
    ScriptedPlanner planner(/*no_path=*/0, /*moves=*/4);
    ServerOptions so;
    so.listen = "127.0.0.1:0";
    so.enable_spm = false;
    ServerBackends backends;
    backends.planner = &planner;
    auto first = PredreconServer::Start(so, backends);
    ASSERT_TRUE(first.ok()) << first.status();
    std::unique_ptr<PredreconServer> server = std::move(*first);
    so.listen = absl::StrCat("127.0.0.1:", server->port());
    ServiceOptions s;
    s.planner_address = so.listen;
    auto services = MissionServices::Connect(s);
    ASSERT_TRUE(services.ok()) << services.status();
    std::thread restarter([&] {
      while (planner.calls() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      server->Shutdown(absl::ZeroDuration());
      if (!comes_back) return;
      std::this_thread::sleep_for(std::chrono::seconds(3));
      auto again = PredreconServer::Start(so, backends);
      ASSERT_TRUE(again.ok()) << again.status();
      server = std::move(*again);
    });
    const auto start = std::chrono::steady_clock::now();
    auto result = RunMission(scene, o, services->get());
    const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    restarter.join();
    ASSERT_TRUE(result.ok()) << result.status();
    EXPECT_EQ(result->planner_outages, 1);
    EXPECT_EQ(result->failed_cycles, 0);
    EXPECT_EQ(result->collisions, 0);
    EXPECT_TRUE(Contains(log, "the planner cannot be reached")) << (log.empty() ? "" : log.back());
    if (comes_back) {
      EXPECT_TRUE(result->completed) << result->stop_reason;
      EXPECT_EQ(planner.calls(), 4 + 1);
      EXPECT_GE(result->planner_outage_s, 2.5);
      EXPECT_TRUE(Contains(log, "the planner answers again after"));
      // The first plan after the outage starts where the second one ended its
      // nudge, or short of it: the drone held its position, it did not wander.
      EXPECT_LT((planner.positions()[2] - planner.positions()[1]).norm(), 0.6);
    } else {
      EXPECT_FALSE(result->completed);
      EXPECT_THAT(result->stop_reason, HasSubstr("the planner could not be reached for"));
      EXPECT_GE(result->planner_outage_s, 2.0);
      EXPECT_GE(wall_s, 2.0);
      EXPECT_EQ(planner.calls(), 2);
    }
  }
}

// Plans short back-and-forth moves, with a little wall time each (so a
// restarted service's reconnect can happen within the mission), until
// `done` is set; then COMPLETE. Records the prediction each plan got.
class WaitingPlanner : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& in, const StopCondition&) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    std::lock_guard<std::mutex> lock(mu_);
    const int call = static_cast<int>(predicted_points_.size());
    predicted_points_.push_back(in.predicted_surface.size());
    v1::PlanResponse r;
    r.mutable_timings()->set_uncovered_ms(1.0);
    if ((done_ && ++after_done_ > 2) || call >= 400) {
      r.set_status(v1::PLAN_STATUS_COMPLETE);
      r.set_complete(true);
      r.set_message("scripted: done");
    } else {
      r.set_status(v1::PLAN_STATUS_OK);
      *r.mutable_trajectory() = Nudge(in, call % 2 == 0 ? 0.3 : -0.3);
    }
    return r;
  }
  // What it was asked, read once the mission is over (under the lock, which
  // orders the server thread's writes before the test's reads).
  const std::vector<std::size_t>& predicted_points() {
    std::lock_guard<std::mutex> lock(mu_);
    return predicted_points_;
  }
  std::atomic<bool> done_{false};

 private:
  std::mutex mu_;
  std::vector<std::size_t> predicted_points_;
  int after_done_ = 0;
};

// A predictor that counts its calls, answering with `inner`.
class CountingPredictor : public spm::SurfacePredictor {
 public:
  explicit CountingPredictor(spm::SurfacePredictor* inner) : inner_(inner) {}
  absl::StatusOr<spm::Prediction> Predict(const spm::PredictionInput& input, const StopCondition& stop) override {
    ++calls_;
    return inner_->Predict(input, stop);
  }
  absl::StatusOr<spm::ModelDescription> Describe() const override { return inner_->Describe(); }
  int calls() const { return calls_; }

 private:
  spm::SurfacePredictor* inner_;
  std::atomic<int> calls_{0};
};

// The SPM's server is killed mid-mission and started again: meanwhile the
// planner gets the last prediction (the flight goes on, no cycle fails), and
// once the SPM answers again its predictions are used again.
TEST(MissionTest, AnSpmRestartedMidMissionIsUsedAgain) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("spm_outage"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.predict_period_s = 0.5;
  const PointCloud3f truth = TrueSurface(scene, 2000);
  ASSERT_FALSE(truth.empty());
  eval::OraclePredictor oracle(truth);
  CountingPredictor predictor(&oracle);
  ServerOptions so;
  so.listen = "127.0.0.1:0";
  so.enable_planner = false;
  ServerBackends backends;
  backends.predictor = &predictor;
  auto first = PredreconServer::Start(so, backends);
  ASSERT_TRUE(first.ok()) << first.status();
  std::unique_ptr<PredreconServer> server = std::move(*first);
  so.listen = absl::StrCat("127.0.0.1:", server->port());
  WaitingPlanner planner;
  ServiceOptions s;
  s.spm_address = so.listen;
  s.planner = &planner;
  auto services = MissionServices::Connect(s);
  ASSERT_TRUE(services.ok()) << services.status();
  std::atomic<int> calls_before_restart{0};
  std::thread restarter([&] {
    while (predictor.calls() < 2) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    server->Shutdown(absl::ZeroDuration());
    server.reset();
    std::this_thread::sleep_for(std::chrono::milliseconds(800));
    calls_before_restart = predictor.calls();
    auto again = PredreconServer::Start(so, backends);
    ASSERT_TRUE(again.ok()) << again.status();
    server = std::move(*again);
    // Two predictions from the restarted server, then the mission may end.
    while (predictor.calls() < calls_before_restart + 2 && !planner.done_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    planner.done_ = true;
  });
  auto result = RunMission(scene, o, services->get());
  restarter.join();
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_EQ(result->failed_cycles, 0);
  EXPECT_EQ(result->collisions, 0);
  EXPECT_GE(predictor.calls(), calls_before_restart + 2) << "the restarted SPM was not asked again";
  EXPECT_TRUE(Contains(log, "SurfacePrediction is UNAVAILABLE")) << (log.empty() ? "" : log.back());
  EXPECT_TRUE(Contains(log, "keeping the last prediction"));
  ASSERT_FALSE(planner.predicted_points().empty());
  // After the first prediction every plan had one: during the outage the last.
  const auto first_with = std::find(planner.predicted_points().begin(), planner.predicted_points().end(), 2000u);
  ASSERT_NE(first_with, planner.predicted_points().end());
  for (auto it = first_with; it != planner.predicted_points().end(); ++it) EXPECT_EQ(*it, 2000u);
}

// The same with the SPM in its own process (predrecon-server --services=spm,
// the shipped weights): killed with SIGKILL mid-mission and started again on
// the same port.
TEST(MissionTest, AnSpmProcessKilledMidMissionIsUsedAgainOnceRestarted) {
  const sim::Scene scene = BoxHouse();
  std::atomic<int> predictions{0};
  MissionOptions o = FastOptions(scene, TempFolder("spm_killed"), nullptr);
  std::mutex log_mu;
  std::vector<std::string> log;
  o.log = [&](const std::string& line) {
    std::lock_guard<std::mutex> lock(log_mu);
    log.push_back(line);
    std::cout << line << std::endl;
    if (absl::StrContains(line, "surface prediction from model")) ++predictions;
  };
  o.write_pictures = false;
  o.capture.write_images = false;
  o.predict_period_s = 0.5;
  const std::vector<std::string> args = {"--services=spm", "--spm_weights=" PREDRECON_SOURCE_DIR "/models/spm.weights",
                                         "--spm_device=cpu"};
  const auto start_server = [&](const std::string& listen, std::string* port) {
    std::vector<std::string> a = args;
    a.push_back("--listen=" + listen);
    testing::Child child = testing::Spawn(PREDRECON_SERVER_BIN, a);
    std::smatch m;
    const std::string out =
        testing::ReadUntil(child.out, std::regex("listening on 127\\.0\\.0\\.1:(\\d+)"), std::chrono::seconds(60), &m);
    EXPECT_FALSE(m.empty()) << out;
    if (!m.empty() && port != nullptr) *port = m[1].str();
    return child;
  };
  std::string port;
  testing::Child server = start_server("127.0.0.1:0", &port);
  ASSERT_FALSE(port.empty());
  WaitingPlanner planner;
  ServiceOptions s;
  s.spm_address = "127.0.0.1:" + port;
  s.planner = &planner;
  auto services = MissionServices::Connect(s);
  ASSERT_TRUE(services.ok()) << services.status();
  std::thread restarter([&] {
    while (predictions < 1) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    kill(server.pid, SIGKILL);
    testing::WaitExit(server.pid, std::chrono::seconds(10));
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    server = start_server("127.0.0.1:" + port, nullptr);
    while (predictions < 2 && !planner.done_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    planner.done_ = true;
  });
  auto result = RunMission(scene, o, services->get());
  restarter.join();
  kill(server.pid, SIGTERM);
  testing::WaitExit(server.pid, std::chrono::seconds(20));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_EQ(result->failed_cycles, 0);
  EXPECT_EQ(predictions.load(), 2) << "the restarted SPM's predictions were not used";
  std::lock_guard<std::mutex> log_lock(log_mu);
  EXPECT_TRUE(Contains(log, "SurfacePrediction is UNAVAILABLE")) << (log.empty() ? "" : log.back());
  const auto first_with = std::find_if(planner.predicted_points().begin(), planner.predicted_points().end(),
                                       [](std::size_t n) { return n > 0; });
  ASSERT_NE(first_with, planner.predicted_points().end());
  for (auto it = first_with; it != planner.predicted_points().end(); ++it) EXPECT_GT(*it, 0u);
}

TEST(MissionTest, StopsAfterTooManyCyclesWithoutATrajectory) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("never"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.max_failed_cycles = 5;
  ScriptedPlanner planner(/*no_path=*/1000, 0);
  ServiceOptions s;
  s.planner = &planner;
  auto services = MissionServices::Connect(s);
  ASSERT_TRUE(services.ok());
  auto result = RunMission(scene, o, services->get());
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_FALSE(result->completed);
  EXPECT_EQ(result->planning_cycles, 5);
  EXPECT_THAT(result->stop_reason, HasSubstr("5 planning cycles in a row without a trajectory"));
  EXPECT_TRUE(std::filesystem::exists(o.out_dir + "/report.json"));
}

// Real building shapes the fan-shaped cylinders struggled with: a narrow
// block (5 m deep) and a U footprint with a 4 m yard. With the ground truth
// as the prediction, each mission ends COMPLETE, covers >= 90 % and never
// touches the building.
sim::Scene SceneOf(const std::string& name, const sim::BuildingSpec& spec) {
  auto mesh = sim::GenerateBuilding(spec);
  EXPECT_TRUE(mesh.ok()) << mesh.status();
  auto scene = sim::MakeScene(name, *std::move(mesh));
  EXPECT_TRUE(scene.ok()) << scene.status();
  return *scene;
}

void ExpectCompleteMission(const sim::Scene& scene, const std::string& folder) {
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder(folder), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.max_flight_time_s = 900;
  const PointCloud3f truth = TrueSurface(scene, 8192);
  ASSERT_FALSE(truth.empty());
  eval::OraclePredictor predictor(truth);
  auto result = FlyWith(scene, o, nullptr, &predictor);
  ASSERT_TRUE(result.ok()) << result.status();
  std::cout << scene.name << ": " << result->stop_reason << ", coverage " << result->coverage << ", path "
            << result->path_length_m << " m" << std::endl;
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_GE(result->coverage, 0.90);
  EXPECT_EQ(result->collisions, 0);
}

TEST(MissionTest, ANarrowBlockEndsComplete) {
  SKIP_IF_SANITIZED();
  sim::BuildingSpec spec;
  spec.footprint = sim::Footprint::kRectangle;
  spec.length_m = 14.0;
  spec.width_m = 5.0;
  spec.storeys = 3;
  spec.roof = sim::RoofShape::kFlat;
  ExpectCompleteMission(SceneOf("narrow_block", spec), "narrow");
}

TEST(MissionTest, AUShapedBuildingEndsComplete) {
  SKIP_IF_SANITIZED();
  sim::BuildingSpec spec;
  spec.footprint = sim::Footprint::kU;
  spec.length_m = 14.0;
  spec.width_m = 11.0;
  spec.wing_width_m = 5.0;
  spec.storeys = 2;
  spec.roof = sim::RoofShape::kFlat;
  ExpectCompleteMission(SceneOf("u_shape", spec), "u_shape");
}

// The fixed compute-latency model and the planner's count budgets: the same
// mission gives the same figures on every run, whatever the machine's load.
TEST(MissionTest, TheSameMissionGivesTheSameFigures) {
  const sim::Scene scene = BoxHouse();
  const PointCloud3f truth = TrueSurface(scene, 4096);
  ASSERT_FALSE(truth.empty());
  std::vector<google::protobuf::Struct> reports;
  for (int run = 0; run < 2; ++run) {
    std::vector<std::string> log;
    MissionOptions o = FastOptions(scene, TempFolder(absl::StrCat("repeat_", run)), &log);
    o.write_pictures = false;
    o.capture.write_images = false;
    o.max_flight_time_s = 45;
    eval::OraclePredictor predictor(truth);
    auto result = FlyWith(scene, o, nullptr, &predictor);
    ASSERT_TRUE(result.ok()) << result.status();
    EXPECT_GT(result->planning_cycles, 3);
    EXPECT_GT(result->path_length_m, 5.0);
    reports.push_back(ReadJson(o.out_dir + "/report.json"));
  }
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  for (const char* key : {"path_length_m", "flight_time_s", "images", "planning_cycles", "coverage", "collisions",
                          "safety_stops", "failed_cycles"}) {
    ASSERT_TRUE(reports[0].fields().contains(key)) << key;
    EXPECT_EQ(reports[0].fields().at(key).number_value(), reports[1].fields().at(key).number_value()) << key;
  }
}

// The safety monitor: a trajectory into the building is stopped before
// contact (the drone brakes, holds and replans); without it, the drone hits
// the wall.
TEST(MissionTest, TheSafetyMonitorStopsBeforeAWallAhead) {
  const sim::Scene scene = BoxHouse();
  for (const bool monitor : {true, false}) {
    std::vector<std::string> log;
    MissionOptions o = FastOptions(scene, TempFolder(monitor ? "safety_on" : "safety_off"), &log);
    o.write_pictures = false;
    o.capture.write_images = false;
    if (!monitor) o.safety.horizon_s = 0;
    IntoTheBuildingPlanner planner;
    auto result = FlyWith(scene, o, &planner, nullptr);
    ASSERT_TRUE(result.ok()) << result.status();
    if (monitor) {
      EXPECT_TRUE(result->completed) << result->stop_reason;
      EXPECT_GE(result->safety_stops, 1);
      EXPECT_EQ(result->collisions, 0);
      EXPECT_TRUE(Contains(log, "safety stop at t"));
    } else {
      EXPECT_EQ(result->safety_stops, 0);
      EXPECT_GE(result->collisions, 1) << "the scripted trajectory must cross the building for this test to mean anything";
    }
  }
}

// The planner owns the mission's progress: the client sends back the
// MissionState of the last response unchanged (NO_PATH ones too), never
// moves on its own after failures, and reports what the planner gave up.
TEST(MissionTest, SendsTheMissionStateBackUnchanged) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("state"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.hover_before_replan_s = 0.5;
  StatefulPlanner planner;
  auto result = FlyWith(scene, o, &planner, nullptr);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed) << result->stop_reason;
  ASSERT_EQ(planner.states().size(), 8u);
  EXPECT_EQ(planner.states()[0].ShortDebugString(), v1::MissionState().ShortDebugString());
  for (std::size_t i = 1; i < planner.states().size(); ++i) {
    EXPECT_EQ(planner.states()[i].ShortDebugString(), planner.returned()[i - 1].ShortDebugString()) << i;
  }
  // Six NO_PATH in a row: the drone held its position (no side-steps).
  for (int i = 1; i <= 6; ++i) EXPECT_LT((planner.positions()[i] - planner.positions()[0]).norm(), 0.15) << i;
  const google::protobuf::Struct report = ReadJson(o.out_dir + "/report.json");
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  const auto& given_up = report.fields().at("given_up").struct_value().fields();
  EXPECT_EQ(given_up.at("regions").number_value(), 2);
  EXPECT_EQ(given_up.at("unreachable").number_value(), 1);
  EXPECT_EQ(given_up.at("no_viewpoint").number_value(), 1);
}

// The map goes as a delta on the snapshot the planner answered last; a
// planner that lacks it says so and gets the whole map at once, in the same
// cycle (no failed cycle, no hover).
TEST(MissionTest, SendsMapDeltasAndTheWholeMapWhenThePlannerLacksTheBase) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("deltas"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  ForgetfulPlanner planner(/*moves=*/8);
  auto result = FlyWith(scene, o, &planner, nullptr);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed) << result->stop_reason;
  EXPECT_EQ(result->planning_cycles, 9);
  // Every cycle after the first sent a delta; every third call (retries
  // counted) found the planner without its base: cycles 2, 4, 6 and 8.
  EXPECT_EQ(planner.deltas(), 8);
  EXPECT_EQ(planner.refused(), 4);
  EXPECT_EQ(planner.whole_after_refusal(), planner.refused());
  // The map the planner holds grows as the drone's does.
  const std::vector<int64_t> occupied = planner.occupied();
  ASSERT_EQ(occupied.size(), 9u);
  EXPECT_GT(occupied.back(), occupied.front());
  const google::protobuf::Struct report = ReadJson(o.out_dir + "/report.json");
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  const auto& map = report.fields().at("map").struct_value().fields();
  EXPECT_EQ(map.at("snapshot_deltas").number_value(), planner.deltas());
  EXPECT_EQ(map.at("snapshot_delta_misses").number_value(), planner.refused());
  // The recording resolves every delta into the whole map it stood for.
  auto recorded = ReadRecordedMission(o.out_dir + "/mission.prmission");
  ASSERT_TRUE(recorded.ok()) << recorded.status();
  EXPECT_TRUE(recorded->truncated.ok()) << recorded->truncated;
  int recorded_deltas = 0;
  for (std::size_t i = 0; i < recorded->cycles.size(); ++i) {
    recorded_deltas += recorded->cycles[i].plan_request().map().has_base();
    EXPECT_FALSE(recorded->WholeMap(i).has_base());
    EXPECT_GE(recorded->WholeMap(i).block_count(), recorded->cycles[i].plan_request().map().block_count());
  }
  EXPECT_EQ(recorded_deltas, planner.deltas() - planner.refused());

  // Off: the whole map every time.
  MissionOptions whole = FastOptions(scene, TempFolder("no_deltas"), &log);
  whole.write_pictures = false;
  whole.capture.write_images = false;
  whole.snapshot_deltas = false;
  ForgetfulPlanner other(/*moves=*/8);
  ASSERT_TRUE(FlyWith(scene, whole, &other, nullptr).ok());
  EXPECT_EQ(other.deltas(), 0);
  EXPECT_EQ(other.refused(), 0);
}

// SPM UNAVAILABLE (still loading): the planner is asked to explore, without a
// prediction; the client keeps asking the SPM and says so once.
TEST(MissionTest, ExploresWhileTheSpmIsUnavailable) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("spm_unavailable"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.predict_period_s = 0.5;
  LoadingPredictor predictor;
  ScriptedPlanner planner(0, 4);
  auto result = FlyWith(scene, o, &planner, &predictor);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(result->completed);
  EXPECT_EQ(result->mode, "exploration");
  for (std::size_t i = 0; i < planner.modes().size(); ++i) {
    EXPECT_EQ(planner.modes()[i], v1::PLAN_MODE_EXPLORATION) << i;
    EXPECT_EQ(planner.predicted_points()[i], 0u) << i;
  }
  EXPECT_GT(predictor.calls_.load(), 3);  // retried
  int notices = 0;
  for (const auto& line : log) notices += line.find("UNAVAILABLE") != std::string::npos;
  EXPECT_EQ(notices, 1);
}

// With a prediction (the ground truth standing in for the SPM) the planner
// is asked for coverage with the predicted surface.
TEST(MissionTest, SendsThePredictionInCoverageMode) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("oracle"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  const PointCloud3f truth = TrueSurface(scene, 2000);
  ASSERT_FALSE(truth.empty());
  eval::OraclePredictor predictor(truth);
  ScriptedPlanner planner(0, 2);
  auto result = FlyWith(scene, o, &planner, &predictor);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->mode, "coverage");
  ASSERT_FALSE(planner.modes().empty());
  for (std::size_t i = 0; i < planner.modes().size(); ++i) {
    EXPECT_EQ(planner.modes()[i], v1::PLAN_MODE_COVERAGE);
    EXPECT_EQ(planner.predicted_points()[i], 2000u);
  }
  EXPECT_TRUE(Contains(log, "oracle-ground-truth"));
  EXPECT_FALSE(std::filesystem::is_empty(o.out_dir + "/predictions"));
}

// Explore-then-exploit (Plan3D-like): the predefined orbit first, then the
// map after it as a fixed coarse model; no SurfacePrediction call.
TEST(MissionTest, OrbitMapPriorFliesTheOrbitThenCoversItsMap) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("orbit_map"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.prior = PriorSource::kOrbitMap;
  o.orbit_first = true;
  o.method = "plan3d";
  o.orbit.standoff_m = 3.0;  // a short loop: a short test
  o.orbit.speed_share = 1.0;
  o.predict_period_s = 0.5;
  LoadingPredictor predictor;
  ScriptedPlanner planner(0, 4);
  auto result = FlyWith(scene, o, &planner, &predictor);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(predictor.calls_.load(), 0);
  EXPECT_EQ(result->mode, "coverage");
  ASSERT_GE(planner.modes().size(), 2u);
  for (std::size_t i = 0; i < planner.modes().size(); ++i) {
    EXPECT_EQ(planner.modes()[i], v1::PLAN_MODE_COVERAGE) << i;
    EXPECT_GT(planner.predicted_points()[i], 500u) << i;
    EXPECT_EQ(planner.predicted_points()[i], planner.predicted_points()[0]) << "the coarse model stays fixed";
  }
  EXPECT_TRUE(Contains(log, "predefined orbit"));
  // Once round at 3 m from the footprint before the first plan.
  const Bounds3d target = scene.target_bounds;
  const double loop = 2 * (target.sizes().x() + target.sizes().y()) + 2 * M_PI * o.orbit.standoff_m;
  EXPECT_GT(result->path_length_m, 0.95 * loop);
  EXPECT_GT(planner.times()[0], loop / o.config.limits().max_velocity_mps());
  const google::protobuf::Struct report = ReadJson(o.out_dir + "/report.json");
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  EXPECT_EQ(report.fields().at("method").string_value(), "plan3d");
  EXPECT_EQ(report.fields().at("prior").string_value(), "orbit_map");
  EXPECT_GT(report.fields().at("coverage").number_value(), 0.3) << "an orbit sees most walls";
}

// The "no SPM" ablation: the map's own surface is what the planner covers.
TEST(MissionTest, ObservedMapPriorSendsTheMapsSurfaceWithoutCallingTheSpm) {
  const sim::Scene scene = BoxHouse();
  std::vector<std::string> log;
  MissionOptions o = FastOptions(scene, TempFolder("observed_map"), &log);
  o.write_pictures = false;
  o.capture.write_images = false;
  o.prior = PriorSource::kObservedMap;
  o.start_azimuth_rad = 0.0;  // the +x side
  LoadingPredictor predictor;
  ScriptedPlanner planner(0, 3);
  auto result = FlyWith(scene, o, &planner, &predictor);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(predictor.calls_.load(), 0);
  ASSERT_FALSE(planner.modes().empty());
  for (std::size_t i = 0; i < planner.modes().size(); ++i) {
    EXPECT_EQ(planner.modes()[i], v1::PLAN_MODE_COVERAGE) << i;
    EXPECT_GT(planner.predicted_points()[i], 0u) << i;
  }
  EXPECT_GT(planner.positions()[0].x(), scene.target_bounds.max().x()) << "started on the +x side";
  // The coverage timeline: rows in time order, coverage never falling, the last one the report's.
  std::ifstream timeline(o.out_dir + "/coverage_timeline.csv");
  std::string line;
  std::getline(timeline, line);
  EXPECT_EQ(line, "time_s,path_length_m,coverage,images");
  double t_prev = -1, c_prev = 0, c_last = -1;
  int rows = 0;
  while (std::getline(timeline, line)) {
    double t, path, c;
    int images;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%d", &t, &path, &c, &images), 4) << line;
    EXPECT_GE(t, t_prev);
    EXPECT_GE(c, c_prev);
    t_prev = t, c_prev = c, c_last = c;
    ++rows;
  }
  EXPECT_GE(rows, 2);
  EXPECT_NEAR(c_last, result->coverage, 1e-4);
}

TEST(MissionTest, OrbitMapPriorNeedsTheOrbit) {
  const sim::Scene scene = BoxHouse();
  MissionOptions o;
  o.config = MissionConfigForScene(scene, DefaultMissionConfig());
  o.prior = PriorSource::kOrbitMap;
  EXPECT_THAT(o.Validate().message(), HasSubstr("orbit_first"));
  o.orbit_first = true;
  EXPECT_TRUE(o.Validate().ok());
  o.orbit.speed_share = 1.5;
  EXPECT_THAT(o.Validate().message(), HasSubstr("speed_share"));
}

}  // namespace
}  // namespace predrecon::client
