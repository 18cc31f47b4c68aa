// predrecon-loadtest's workload and report (tools/loadtest/workload.h,
// report.h): recorded requests re-identified per drone, the three schedules
// and their bounds, percentiles, JSON, Markdown and the plot.
#include <filesystem>
#include <fstream>
#include <set>

#include <gmock/gmock.h>
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "core/recorded_mission.h"
#include "tests/support/requests.h"
#include "tests/support/sanitizers.h"
#include "tools/loadtest/report.h"
#include "tools/loadtest/workload.h"

namespace predrecon::loadtest {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

// A recording of `cycles` cycles at 100 + 2 s * i of mission time; every
// cycle but the first carries a PredictRequest (the first was flown in exploration).
std::string WriteRecording(const std::string& name, int cycles) {
  const std::string path = TempPath(name);
  v1::RecordedMissionHeader header;
  header.set_scene("box_house");
  header.set_drone_id("drone-1");
  auto writer = RecordedMissionWriter::Create(path, header);
  EXPECT_TRUE(writer.ok());
  for (int i = 0; i < cycles; ++i) {
    v1::RecordedPlanningCycle c;
    c.set_cycle(i);
    c.set_time_s(100 + 2.0 * i);
    *c.mutable_plan_request() = testing::ValidPlanRequest();
    c.mutable_plan_request()->set_time_s(100 + 2.0 * i);
    if (i > 0) *c.mutable_predict_request() = testing::ValidPredictRequest();
    EXPECT_TRUE((*writer)->Append(c).ok());
  }
  EXPECT_TRUE((*writer)->Close().ok());
  return path;
}

TEST(LoadtestWorkloadTest, SuffixGivesTheRecordedRequestNewIds) {
  v1::PlanRequest recorded = testing::ValidPlanRequest();
  v1::PlanRequest body = recorded;
  body.clear_drone_id();
  body.clear_request_id();
  const std::string long_id(200, 'x');  // a length that needs a two-byte varint
  v1::PlanRequest sent;
  ASSERT_TRUE(sent.ParseFromString(body.SerializeAsString() + IdentitySuffix("loadtest-drone-3", long_id)));
  EXPECT_EQ(sent.drone_id(), "loadtest-drone-3");
  EXPECT_EQ(sent.request_id(), long_id);
  sent.set_drone_id(recorded.drone_id());
  sent.set_request_id(recorded.request_id());
  EXPECT_EQ(sent.SerializeAsString(), recorded.SerializeAsString());

  v1::PredictRequest predict = testing::ValidPredictRequest();
  predict.clear_drone_id();
  predict.clear_request_id();
  v1::PredictRequest got;
  ASSERT_TRUE(got.ParseFromString(predict.SerializeAsString() + IdentitySuffix("d", "r")));
  EXPECT_EQ(got.drone_id(), "d");
  EXPECT_EQ(got.request_id(), "r");
  EXPECT_EQ(got.partial_surface().SerializeAsString(), testing::ValidPredictRequest().partial_surface().SerializeAsString());
}

TEST(LoadtestWorkloadTest, LoadsCallsInTimeOrderWithoutIds) {
  const std::string path = WriteRecording("three.prmission", 3);
  auto r = LoadRecording(path, WorkloadOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->cycles, 3);
  EXPECT_EQ(r->scene, "box_house");
  ASSERT_EQ(r->calls.size(), 5u);  // Plan; Predict, Plan; Predict, Plan
  EXPECT_EQ(r->calls[0].rpc, Rpc::kPlan);
  EXPECT_EQ(r->calls[1].rpc, Rpc::kPredict);
  EXPECT_EQ(r->calls[2].rpc, Rpc::kPlan);
  EXPECT_DOUBLE_EQ(r->calls[0].time_s, 0.0);
  EXPECT_DOUBLE_EQ(r->calls[1].time_s, 2.0);
  EXPECT_DOUBLE_EQ(r->calls[4].time_s, 4.0);
  EXPECT_DOUBLE_EQ(r->span_s, 4.0);
  EXPECT_DOUBLE_EQ(r->mean_interval_s, 2.0);
  v1::PlanRequest plan;
  ASSERT_TRUE(plan.ParseFromString(r->calls[0].body));
  EXPECT_TRUE(plan.drone_id().empty());
  EXPECT_TRUE(plan.request_id().empty());

  WorkloadOptions predict_only;
  predict_only.plan = false;
  auto p = LoadRecording(path, predict_only);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->calls.size(), 2u);
  WorkloadOptions one;
  one.predict = false;
  one.max_cycles = 1;
  EXPECT_EQ(LoadRecording(path, one)->calls.size(), 1u);
  one.predict = true;
  one.plan = false;
  EXPECT_EQ(LoadRecording(path, one).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(LoadRecording(TempPath("none.prmission"), WorkloadOptions()).status().code(), absl::StatusCode::kNotFound);
}

TEST(LoadtestWorkloadTest, PredictPeriodRepeatsEachCyclesPredictionUntilTheNextCycle) {
  WorkloadOptions o;
  o.predict_period_s = 0.5;
  auto r = LoadRecording(WriteRecording("predict_period.prmission", 3), o);
  ASSERT_TRUE(r.ok()) << r.status();
  // Plan 0; Predict 2, Plan 2, Predict 2.5, 3, 3.5; Predict 4, Plan 4 (the last cycle has no next one).
  std::vector<std::pair<Rpc, double>> got;
  for (const RecordedCall& c : r->calls) got.push_back({c.rpc, c.time_s});
  const std::vector<std::pair<Rpc, double>> want = {
      {Rpc::kPlan, 0},      {Rpc::kPredict, 2},   {Rpc::kPlan, 2},    {Rpc::kPredict, 2.5},
      {Rpc::kPredict, 3},   {Rpc::kPredict, 3.5}, {Rpc::kPredict, 4}, {Rpc::kPlan, 4}};
  EXPECT_EQ(got, want);
  EXPECT_EQ(r->calls[3].body, r->calls[1].body);
  EXPECT_DOUBLE_EQ(r->mean_interval_s, 2.0);
}

std::vector<Send> Drain(Schedule& s) {
  std::vector<Send> out;
  while (auto send = s.Next()) out.push_back(*send);
  return out;
}

TEST(LoadtestScheduleTest, CadenceReplaysTheRecordedTimesPerDroneStaggeredAndLooping) {
  auto r = LoadRecording(WriteRecording("cadence.prmission", 3), WorkloadOptions());
  ASSERT_TRUE(r.ok());
  std::vector<Recording> recordings{*r};
  ScheduleOptions o;
  o.mode = Mode::kCadence;
  o.drones = 2;
  o.duration_s = 13;
  o.speed = 2;  // recorded 0, 2, 4 s -> 0, 1, 2 s; a pass lasts (4 + 2) / 2 = 3 s
  Schedule s(o, &recordings);
  const std::vector<Send> sends = Drain(s);
  // Auto stagger: one mean interval (2 s) / speed / drones = 0.5 s.
  std::vector<std::vector<double>> times(2);
  for (std::size_t i = 0; i < sends.size(); ++i) {
    if (i > 0) {
      EXPECT_LE(sends[i - 1].at_s, sends[i].at_s);
    }
    EXPECT_LT(sends[i].at_s, 13.0);
    EXPECT_EQ(sends[i].sequence, static_cast<int64_t>(i));
    times[sends[i].drone].push_back(sends[i].at_s);
  }
  // Drone 0: passes at 0, 3, 6, 9, 12 s; 5 calls a pass at +0, +1, +1, +2, +2.
  ASSERT_EQ(times[0].size(), 5u * 4 + 1);
  EXPECT_DOUBLE_EQ(times[0][0], 0.0);
  EXPECT_DOUBLE_EQ(times[0][1], 1.0);
  EXPECT_DOUBLE_EQ(times[0][4], 2.0);
  EXPECT_DOUBLE_EQ(times[0][5], 3.0);
  EXPECT_DOUBLE_EQ(times[1][0], 0.5);
  EXPECT_EQ(times[1].size(), 5u * 4 + 1);  // 0.5 .. 12.5
  EXPECT_EQ(sends.back().pass, 4);
  // Request ids are unique per send.
  std::set<std::string> ids;
  for (const Send& send : sends) ids.insert(s.RequestId(send));
  EXPECT_EQ(ids.size(), sends.size());
  EXPECT_EQ(s.DroneId(1), "loadtest-drone-1");
}

TEST(LoadtestScheduleTest, RateSpacesSendsEvenlyOverDronesInTurn) {
  auto r = LoadRecording(WriteRecording("rate.prmission", 2), WorkloadOptions());
  ASSERT_TRUE(r.ok());
  std::vector<Recording> recordings{*r, *r};
  ScheduleOptions o;
  o.mode = Mode::kRate;
  o.drones = 3;
  o.rate_hz = 4;
  o.duration_s = 10;
  o.count = 7;  // the count ends it first
  Schedule s(o, &recordings);
  const std::vector<Send> sends = Drain(s);
  ASSERT_EQ(sends.size(), 7u);
  for (std::size_t i = 0; i < sends.size(); ++i) {
    EXPECT_DOUBLE_EQ(sends[i].at_s, 0.25 * i);
    EXPECT_EQ(sends[i].drone, static_cast<int>(i % 3));
    EXPECT_EQ(sends[i].recording, static_cast<int>(i % 3 % 2));
  }
  // Drone 0's sends walk its recording: calls 0, 1, 2, then 0 of the next pass.
  EXPECT_EQ(sends[0].call, 0u);
  EXPECT_EQ(sends[3].call, 1u);
  EXPECT_EQ(sends[6].call, 2u);
  o.count = 0;
  o.duration_s = 2;
  Schedule by_time(o, &recordings);
  EXPECT_EQ(Drain(by_time).size(), 8u);  // 0, 0.25, ..., 1.75
}

TEST(LoadtestScheduleTest, ClosedLoopHasNoTimesAndStopsAtTheCount) {
  auto r = LoadRecording(WriteRecording("closed.prmission", 2), WorkloadOptions());
  std::vector<Recording> recordings{*r};
  ScheduleOptions o;
  o.mode = Mode::kClosed;
  o.drones = 2;
  o.count = 5;
  Schedule s(o, &recordings);
  const std::vector<Send> sends = Drain(s);
  ASSERT_EQ(sends.size(), 5u);
  for (const Send& send : sends) EXPECT_EQ(send.at_s, 0.0);
}

TEST(LoadtestScheduleTest, OptionsValidate) {
  ScheduleOptions o;
  o.duration_s = 1;
  EXPECT_TRUE(o.Validate().ok());
  o.duration_s = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("count"));
  o.count = 3;
  o.drones = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("drones"));
  o.drones = 1;
  o.mode = Mode::kRate;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("rate_hz"));
  EXPECT_EQ(ParseMode("closed").value(), Mode::kClosed);
  EXPECT_FALSE(ParseMode("burst").ok());
}

RunResult SyntheticRun() {
  RunResult result;
  // Plan: 100 OK calls of 1..100 ms, one a second for 100 s; 3 DEADLINE_EXCEEDED.
  for (int i = 1; i <= 100; ++i) {
    CallRecord c;
    c.rpc = Rpc::kPlan;
    c.drone = i % 2;
    c.scheduled_s = i - 1;
    c.sent_s = c.scheduled_s + 0.001;
    c.latency_ms = i;
    c.response_bytes = 1000;
    result.calls.push_back(c);
  }
  for (int i = 0; i < 3; ++i) {
    CallRecord c;
    c.rpc = Rpc::kPlan;
    c.scheduled_s = 50;
    c.latency_ms = 500;
    c.code = 4;
    result.calls.push_back(c);
  }
  // Predict: 10 OK calls of 5 ms, 1 UNAVAILABLE.
  for (int i = 0; i < 11; ++i) {
    CallRecord c;
    c.rpc = Rpc::kPredict;
    c.scheduled_s = 10 * i;
    c.latency_ms = 5;
    c.code = i == 10 ? 14 : 0;
    result.calls.push_back(c);
  }
  result.wall_s = 100;
  result.first_error_by_code.resize(17);
  result.first_error_by_code[4] = "Deadline Exceeded";
  result.first_error_by_code[14] = "failed to connect";
  return result;
}

RunDescription Description() {
  RunDescription run;
  run.target = "127.0.0.1:1";
  run.mode = "rate";
  run.drones = 2;
  run.rate_hz = 1;
  run.recordings = {"a.prmission (box_house, 3 cycles)"};
  return run;
}

TEST(LoadtestReportTest, PercentilesCountsAndCodes) {
  const Report r = Summarize(Description(), SyntheticRun(), 10);
  ASSERT_EQ(r.rpcs.size(), 3u);
  const RpcSummary& plan = r.rpcs[0];
  EXPECT_EQ(plan.rpc, "Plan");
  EXPECT_EQ(plan.completed, 103);
  EXPECT_EQ(plan.ok, 100);
  EXPECT_EQ(plan.errors, 3);
  EXPECT_EQ(plan.codes.at("OK"), 100);
  EXPECT_EQ(plan.codes.at("DEADLINE_EXCEEDED"), 3);
  EXPECT_DOUBLE_EQ(plan.latency.p50_ms, 50);
  EXPECT_DOUBLE_EQ(plan.latency.p90_ms, 90);
  EXPECT_DOUBLE_EQ(plan.latency.p99_ms, 99);
  EXPECT_DOUBLE_EQ(plan.latency.p999_ms, 100);
  EXPECT_DOUBLE_EQ(plan.latency.max_ms, 100);
  EXPECT_DOUBLE_EQ(plan.latency.mean_ms, 50.5);
  EXPECT_DOUBLE_EQ(plan.ok_per_s, 1.0);
  EXPECT_NEAR(plan.send_lag.max_ms, 1.0, 1e-9);
  EXPECT_DOUBLE_EQ(plan.mean_response_bytes, 1000);
  EXPECT_EQ(r.rpcs[1].rpc, "Predict");
  EXPECT_EQ(r.rpcs[1].codes.at("UNAVAILABLE"), 1);
  EXPECT_EQ(r.rpcs[2].rpc, "all");
  EXPECT_EQ(r.rpcs[2].completed, 114);
  EXPECT_EQ(r.rpcs[2].errors, 4);
  EXPECT_EQ(r.first_error.at("UNAVAILABLE"), "failed to connect");
  // Buckets of 10 s by scheduled time: the first holds Plan 1..10 ms.
  ASSERT_EQ(r.timeline.size(), 11u);
  EXPECT_EQ(r.timeline[0].completed[static_cast<int>(Rpc::kPlan)], 10);
  EXPECT_DOUBLE_EQ(r.timeline[0].max_ms[static_cast<int>(Rpc::kPlan)], 10);
  EXPECT_EQ(r.timeline[5].errors[static_cast<int>(Rpc::kPlan)], 3);
  const Report automatic = Summarize(Description(), SyntheticRun());
  EXPECT_GE(automatic.bucket_s, 0.5);
  EXPECT_LE(automatic.timeline.size(), 70u);
}

TEST(LoadtestReportTest, JsonParsesAndCarriesTheFigures) {
  const std::string json = ToJson(Summarize(Description(), SyntheticRun(), 10));
  google::protobuf::Struct root;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(json, &root).ok()) << json;
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  const auto& rpcs = root.fields().at("rpcs").struct_value().fields();
  const auto& plan = rpcs.at("Plan").struct_value().fields();
  EXPECT_EQ(plan.at("completed").number_value(), 103);
  EXPECT_EQ(plan.at("codes").struct_value().fields().at("DEADLINE_EXCEEDED").number_value(), 3);
  const auto& latency = plan.at("latency_ms").struct_value().fields();
  EXPECT_EQ(latency.at("p99").number_value(), 99);
  EXPECT_EQ(latency.at("p99_9").number_value(), 100);
  EXPECT_EQ(root.fields().at("run").struct_value().fields().at("target").string_value(), "127.0.0.1:1");
  EXPECT_EQ(root.fields().at("timeline").list_value().values_size(), 11);
}

TEST(LoadtestReportTest, MarkdownPlotAndCsvAreWritten) {
  const RunResult result = SyntheticRun();
  const Report r = Summarize(Description(), result, 10);
  const std::string md = ToMarkdown(r);
  EXPECT_THAT(md, HasSubstr("| Plan | 103 | 100 | 3 | 50.0 | 90.0 | 99.0 | 100.0 | 100.0 |"));
  EXPECT_THAT(md, HasSubstr("| Predict | UNAVAILABLE | 1 |"));
  const std::string folder = TempPath("loadtest_report");
  ASSERT_TRUE(WriteReport(folder, r, result).ok());
  for (const char* f : {"report.json", "report.md", "latency.png", "calls.csv"})
    EXPECT_GT(std::filesystem::file_size(folder + "/" + f), 100u) << f;
  std::ifstream csv(folder + "/calls.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 1 + 114);
  // A run with no OK call still gets a plot.
  RunResult failed;
  CallRecord c;
  c.code = 14;
  failed.calls.push_back(c);
  EXPECT_TRUE(WriteLatencyPlot(TempPath("failed.png"), Summarize(Description(), failed)).ok());
}

}  // namespace
}  // namespace predrecon::loadtest
