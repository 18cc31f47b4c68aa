// predrecon-loadtest's runner (tools/loadtest/runner.h) against a fake
// server that takes a fixed time per call: open loop really sends on
// schedule (calls overlap), closed loop keeps the concurrency, each drone
// plans as itself, deadlines are kept, and a stop request ends the run.
#include <atomic>
#include <chrono>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "core/recorded_mission.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "core/grpc/drone_metadata.h"
#include "tests/support/requests.h"
#include "tests/support/sanitizers.h"
#include "tools/loadtest/report.h"
#include "tools/loadtest/runner.h"

namespace predrecon::loadtest {
namespace {

// Sleeps `delay` per call and remembers who called.
class FakeServices final : public v1::Planner::Service, public v1::SurfacePrediction::Service {
 public:
  explicit FakeServices(std::chrono::milliseconds delay) : delay_(delay) {}

  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request, v1::PlanResponse* response) override {
    Enter(request->drone_id(), request->request_id(), request->map().SerializeAsString() ==
                                                          testing::SmallSnapshot().SerializeAsString(),
          context);
    std::this_thread::sleep_for(delay_);
    response->set_request_id(request->request_id());
    Leave();
    return grpc::Status::OK;
  }
  grpc::Status Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                       v1::PredictResponse* response) override {
    Enter(request->drone_id(), request->request_id(), request->partial_surface().SerializeAsString() ==
                                                          testing::ValidPredictRequest().partial_surface().SerializeAsString(),
          context);
    std::this_thread::sleep_for(delay_);
    Leave();
    return grpc::Status::OK;
  }

  int max_in_flight() const { return max_in_flight_; }
  std::set<std::string> drones() {
    std::lock_guard<std::mutex> lock(mu_);
    return drones_;
  }
  std::set<std::string> request_ids() {
    std::lock_guard<std::mutex> lock(mu_);
    return request_ids_;
  }
  int calls() const { return calls_; }
  bool bodies_intact() const { return bodies_intact_; }
  // Whether every call's x-drone-id header (core/grpc/drone_metadata.h) named its body's drone.
  bool headers_match() const { return headers_match_; }

 private:
  void Enter(const std::string& drone, const std::string& request_id, bool body_intact,
             const grpc::ServerContext* context) {
    const auto& metadata = context->client_metadata();
    const auto header = metadata.find(kDroneIdMetadataKey);
    const bool header_matches = metadata.count(kDroneIdMetadataKey) == 1 && header != metadata.end() &&
                                std::string(header->second.data(), header->second.size()) == drone;
    std::lock_guard<std::mutex> lock(mu_);
    headers_match_ = headers_match_ && header_matches;
    drones_.insert(drone);
    request_ids_.insert(request_id);
    ++calls_;
    bodies_intact_ = bodies_intact_ && body_intact;
    max_in_flight_ = std::max(max_in_flight_.load(), ++in_flight_);
  }
  void Leave() { --in_flight_; }

  std::chrono::milliseconds delay_;
  std::mutex mu_;
  std::set<std::string> drones_, request_ids_;
  std::atomic<int> in_flight_{0}, max_in_flight_{0}, calls_{0};
  std::atomic<bool> bodies_intact_{true};
  std::atomic<bool> headers_match_{true};
};

struct FakeServer {
  explicit FakeServer(std::chrono::milliseconds delay) : services(delay) {
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
    builder.RegisterService(static_cast<v1::Planner::Service*>(&services));
    builder.RegisterService(static_cast<v1::SurfacePrediction::Service*>(&services));
    server = builder.BuildAndStart();
  }
  ~FakeServer() { server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1)); }
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }

  FakeServices services;
  int port = 0;
  std::unique_ptr<grpc::Server> server;
};

std::vector<Recording> Recordings(bool with_predict) {
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "runner.prmission").string();
  {
    v1::RecordedMissionHeader header;
    header.set_scene("box_house");
    auto writer = RecordedMissionWriter::Create(path, header);
    EXPECT_TRUE(writer.ok());
    for (int i = 0; i < 2; ++i) {
      v1::RecordedPlanningCycle c;
      c.set_cycle(i);
      c.set_time_s(0.2 * i);
      *c.mutable_plan_request() = testing::ValidPlanRequest();
      if (with_predict) *c.mutable_predict_request() = testing::ValidPredictRequest();
      EXPECT_TRUE((*writer)->Append(c).ok());
    }
  }
  auto r = LoadRecording(path, WorkloadOptions());
  EXPECT_TRUE(r.ok()) << r.status();
  return {*r};
}

TEST(LoadtestRunnerTest, OpenLoopSendsOnScheduleWhileEarlierCallsAreOutstanding) {
  FakeServer server(std::chrono::milliseconds(300));
  ASSERT_NE(server.server, nullptr);
  const std::vector<Recording> recordings = Recordings(/*with_predict=*/true);
  ScheduleOptions so;
  so.mode = Mode::kRate;
  so.drones = 2;
  so.rate_hz = 40;
  so.count = 12;  // 0 .. 0.275 s
  Schedule schedule(so, &recordings);
  RunOptions ro;
  ro.target = server.address();
  int progress_calls = 0;
  ro.progress_period_s = 0.1;
  ro.progress = [&](const Progress&) { ++progress_calls; };
  const auto start = std::chrono::steady_clock::now();
  auto result = RunLoad(ro, &schedule, recordings);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->calls.size(), 12u);
  for (const CallRecord& c : result->calls) {
    EXPECT_EQ(c.code, 0);
    EXPECT_GE(c.latency_ms, 290);
    EXPECT_LT(c.sent_s - c.scheduled_s, 0.2);  // sent on time, not after the previous came back
  }
  // Closed loop would need 12 x 0.3 s; open loop about 0.3 + 0.3 s.
  EXPECT_LT(wall_s, 2.0 + 2.5);  // connection set-up (up to 2 s) + schedule + slack
  EXPECT_LT(result->wall_s, 2.0);
  EXPECT_GE(server.services.max_in_flight(), 4);
  EXPECT_EQ(server.services.drones(), (std::set<std::string>{"loadtest-drone-0", "loadtest-drone-1"}));
  EXPECT_EQ(server.services.request_ids().size(), 12u);
  EXPECT_TRUE(server.services.bodies_intact());
  EXPECT_TRUE(server.services.headers_match()) << "every call carries its drone in x-drone-id";
  EXPECT_GE(progress_calls, 2);
  const Report report = Summarize(RunDescription(), *result);
  EXPECT_EQ(report.rpcs.size(), 3u);  // Plan, Predict, all
  EXPECT_EQ(report.rpcs.back().ok, 12);
}

// A planner that holds no drone's map: it refuses every map delta, as a
// restarted planner would.
class NoBasePlanner final : public v1::Planner::Service {
 public:
  grpc::Status Plan(grpc::ServerContext*, const v1::PlanRequest* request, v1::PlanResponse* response) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (request->map().has_base()) {
      ++deltas_;
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "map.base: no map of the drone");
    }
    ++whole_;
    response->set_request_id(request->request_id());
    return grpc::Status::OK;
  }
  int deltas() {
    std::lock_guard<std::mutex> lock(mu_);
    return deltas_;
  }
  int whole() {
    std::lock_guard<std::mutex> lock(mu_);
    return whole_;
  }

 private:
  std::mutex mu_;
  int deltas_ = 0, whole_ = 0;
};

// A Plan whose map is a delta the planner lacks the base of goes again with
// the whole map, at once, and counts as one OK call (its latency both calls').
TEST(LoadtestRunnerTest, AMapDeltaThePlannerLacksTheBaseOfIsSentAgainWhole) {
  NoBasePlanner planner;
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&planner);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  ASSERT_NE(server, nullptr);
  v1::PlanRequest whole = testing::ValidPlanRequest();
  whole.clear_drone_id();
  whole.clear_request_id();
  v1::PlanRequest delta = whole;
  delta.mutable_map()->mutable_base()->set_map_version(6);
  Recording recording;
  recording.scene = "box_house";
  recording.calls = {{Rpc::kPlan, 0.0, whole.SerializeAsString(), ""},
                     {Rpc::kPlan, 0.1, delta.SerializeAsString(), whole.SerializeAsString()},
                     {Rpc::kPlan, 0.2, delta.SerializeAsString(), whole.SerializeAsString()}};
  recording.span_s = 0.2;
  recording.mean_interval_s = 0.1;
  recording.cycles = 3;
  const std::vector<Recording> recordings = {recording};
  ScheduleOptions so;
  so.mode = Mode::kCadence;
  so.count = 3;
  Schedule schedule(so, &recordings);
  RunOptions ro;
  ro.target = "127.0.0.1:" + std::to_string(port);
  auto result = RunLoad(ro, &schedule, recordings);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->calls.size(), 3u);
  int retried = 0;
  for (const CallRecord& c : result->calls) {
    EXPECT_EQ(c.code, 0);
    retried += c.whole_map_retry;
  }
  EXPECT_EQ(retried, 2);
  EXPECT_EQ(planner.deltas(), 2);
  EXPECT_EQ(planner.whole(), 3);
  const Report report = Summarize(RunDescription(), *result);
  EXPECT_EQ(report.rpcs.front().whole_map_retries, 2);
  EXPECT_EQ(report.rpcs.front().errors, 0);
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
}

TEST(LoadtestRunnerTest, ClosedLoopKeepsTheConcurrency) {
  FakeServer server(std::chrono::milliseconds(50));
  const std::vector<Recording> recordings = Recordings(/*with_predict=*/false);
  ScheduleOptions so;
  so.mode = Mode::kClosed;
  so.drones = 3;
  so.count = 12;
  Schedule schedule(so, &recordings);
  RunOptions ro;
  ro.target = server.address();
  ro.concurrency = 2;
  auto result = RunLoad(ro, &schedule, recordings);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->calls.size(), 12u);
  EXPECT_EQ(server.services.max_in_flight(), 2);
  EXPECT_GE(result->wall_s, 6 * 0.05 * 0.9);  // 12 calls two at a time
  EXPECT_EQ(server.services.drones().size(), 3u);
}

TEST(LoadtestRunnerTest, DeadlinesAreKeptAndReportedAsDeadlineExceeded) {
  // The server holds each call far past its deadline (longer under a sanitizer, where sending
  // lags the schedule more).
  const int hold_ms = 400 * testing::kSanitizerSlowdown;
  FakeServer server{std::chrono::milliseconds(hold_ms)};
  const std::vector<Recording> recordings = Recordings(/*with_predict=*/false);
  ScheduleOptions so;
  so.mode = Mode::kRate;
  so.rate_hz = 20;
  so.count = 4;
  Schedule schedule(so, &recordings);
  RunOptions ro;
  ro.target = server.address();
  ro.deadline_ms = 100;
  auto result = RunLoad(ro, &schedule, recordings);
  ASSERT_TRUE(result.ok());
  ASSERT_EQ(result->calls.size(), 4u);
  for (const CallRecord& c : result->calls) {
    EXPECT_EQ(c.code, static_cast<int>(grpc::StatusCode::DEADLINE_EXCEEDED));
    EXPECT_LT(c.latency_ms, hold_ms - 50);
  }
  EXPECT_FALSE(result->first_error_by_code[4].empty());
}

TEST(LoadtestRunnerTest, AStopRequestEndsTheRun) {
  FakeServer server(std::chrono::milliseconds(1));
  const std::vector<Recording> recordings = Recordings(/*with_predict=*/false);
  ScheduleOptions so;
  so.mode = Mode::kRate;
  so.rate_hz = 10;
  so.duration_s = 60;
  Schedule schedule(so, &recordings);
  std::atomic<bool> stop{false};
  RunOptions ro;
  ro.target = server.address();
  ro.stop = &stop;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // after the up-to-2-s connect
    stop = true;
  });
  auto result = RunLoad(ro, &schedule, recordings);
  stopper.join();
  ASSERT_TRUE(result.ok());
  EXPECT_TRUE(result->stopped);
  EXPECT_LT(result->calls.size(), 40u);
}

TEST(LoadtestRunnerTest, BadOptionsAreRejected) {
  const std::vector<Recording> recordings = Recordings(false);
  ScheduleOptions so;
  so.count = 1;
  Schedule schedule(so, &recordings);
  RunOptions ro;
  EXPECT_EQ(RunLoad(ro, &schedule, recordings).status().code(), absl::StatusCode::kInvalidArgument);
  ro.target = "127.0.0.1:1";
  ro.deadline_ms = 0;
  EXPECT_EQ(RunLoad(ro, &schedule, recordings).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace predrecon::loadtest
