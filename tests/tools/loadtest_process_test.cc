// predrecon-loadtest as a process against a real predrecon-server on a
// loopback port: a tiny recording written here, 2 drones, each mode bounded
// by a count or a duration; the JSON report's counts match what the schedule
// sends, no errors against a healthy server, percentiles ordered; an
// unreachable target is reported as UNAVAILABLE errors (exit 3), not a hang.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include "core/recorded_mission.h"
#include "tests/support/child_process.h"
#include "tests/support/sanitizers.h"
#include "tests/support/requests.h"
#include "tools/loadtest/workload.h"

namespace predrecon::loadtest {
namespace {

using ::testing::HasSubstr;
using Fields = google::protobuf::Map<std::string, google::protobuf::Value>;

std::string Temp(const std::string& name) { return (std::filesystem::path(::testing::TempDir()) / name).string(); }

// Three cycles 0.5 s apart; the first without a prediction (exploration).
std::string TinyRecording() {
  const std::string path = Temp("loadtest_tiny.prmission");
  v1::RecordedMissionHeader header;
  header.set_scene("small test map");
  auto writer = RecordedMissionWriter::Create(path, header);
  EXPECT_TRUE(writer.ok());
  for (int i = 0; i < 3; ++i) {
    v1::RecordedPlanningCycle c;
    c.set_cycle(i);
    c.set_time_s(20 + 0.5 * i);
    *c.mutable_plan_request() = testing::ValidPlanRequest();
    if (i > 0) *c.mutable_predict_request() = testing::ValidPredictRequest();
    EXPECT_TRUE((*writer)->Append(c).ok());
  }
  EXPECT_TRUE((*writer)->Close().ok());
  return path;
}

class LoadtestProcessTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    recording_ = new std::string(TinyRecording());
    // Admission control off: these tests check what the load generator sends
    // and counts, and on a loaded machine the server's defaults refuse a
    // drone's third outstanding Predict (RESOURCE_EXHAUSTED; fresh-clone CI
    // saw 2 of 16). Admission has its own tests (tests/server/admission_*).
    server_ = testing::Spawn(PREDRECON_SERVER_BIN,
                             {"--listen=127.0.0.1:0", "--services=spm,planner", "--grace_period_s=1",
                              "--max_inflight_plan=0", "--max_inflight_predict=0",
                              std::string("--spm_weights=") + PREDRECON_SOURCE_DIR + "/models/spm.weights"});
    std::smatch m;
    const std::string out = testing::ReadUntil(server_.out, std::regex("listening on 127\\.0\\.0\\.1:(\\d+)"),
                                               std::chrono::seconds(60), &m);
    ASSERT_FALSE(m.empty()) << out;
    address_ = new std::string("127.0.0.1:" + m[1].str());
  }
  static void TearDownTestSuite() {
    if (server_.pid > 0) {
      kill(server_.pid, SIGTERM);
      testing::WaitExit(server_.pid, std::chrono::seconds(15));
      close(server_.out);
    }
    delete recording_;
    delete address_;
  }

  // Runs the loadtest; returns its exit code and parses report.json into `report`.
  int RunLoadtest(const std::string& name, const std::vector<std::string>& flags, google::protobuf::Struct* report,
                  std::string* output) {
    const std::string out = Temp("loadtest_" + name);
    std::filesystem::remove_all(out);
    std::vector<std::string> args = {"--recordings=" + *recording_, "--drones=2", "--out=" + out,
                                     "--progress_period_s=0.5"};
    args.insert(args.end(), flags.begin(), flags.end());
    const int rc = testing::RunToExit(PREDRECON_LOADTEST_BIN, args, std::chrono::seconds(60), output);
    std::ifstream in(out + "/report.json");
    std::stringstream json;
    json << in.rdbuf();
    EXPECT_TRUE(google::protobuf::util::JsonStringToMessage(json.str(), report).ok()) << *output;
    for (const char* f : {"report.md", "latency.png", "calls.csv"})
      EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
    return rc;
  }

  // What the tool's schedule sends for these options (the same code, here in-process).
  static int64_t ExpectedSends(const ScheduleOptions& o) {
    auto r = LoadRecording(*recording_, WorkloadOptions());
    EXPECT_TRUE(r.ok());
    std::vector<Recording> recordings{*r};
    Schedule s(o, &recordings);
    int64_t n = 0;
    while (s.Next()) ++n;
    return n;
  }

  static void ExpectHealthy(const google::protobuf::Struct& report, int64_t sent, const std::string& output) {
    const Fields& rpcs = report.fields().at("rpcs").struct_value().fields();
    const Fields& all = rpcs.at("all").struct_value().fields();
    EXPECT_EQ(all.at("completed").number_value(), sent) << output;
    EXPECT_EQ(all.at("ok").number_value(), sent) << output;
    EXPECT_EQ(all.at("errors").number_value(), 0) << output;
    EXPECT_EQ(all.at("codes").struct_value().fields().at("OK").number_value(), sent);
    double per_rpc = 0;
    for (const char* rpc : {"Plan", "Predict"}) {
      ASSERT_TRUE(rpcs.contains(rpc)) << rpc << "\n" << output;
      const Fields& r = rpcs.at(rpc).struct_value().fields();
      per_rpc += r.at("completed").number_value();
      const Fields& l = r.at("latency_ms").struct_value().fields();
      EXPECT_GT(l.at("p50").number_value(), 0);
      EXPECT_LE(l.at("p50").number_value(), l.at("p90").number_value());
      EXPECT_LE(l.at("p90").number_value(), l.at("p99").number_value());
      EXPECT_LE(l.at("p99").number_value(), l.at("p99_9").number_value());
      EXPECT_LE(l.at("p99_9").number_value(), l.at("max").number_value());
      EXPECT_GT(r.at("ok_per_s").number_value(), 0);
    }
    EXPECT_EQ(per_rpc, sent);
    EXPECT_GT(report.fields().at("timeline").list_value().values_size(), 0);
  }

  static std::string* recording_;
  static std::string* address_;
  static testing::Child server_;
};

std::string* LoadtestProcessTest::recording_ = nullptr;
std::string* LoadtestProcessTest::address_ = nullptr;
testing::Child LoadtestProcessTest::server_;

TEST_F(LoadtestProcessTest, RateModeSendsTheCountWithoutErrors) {
  google::protobuf::Struct report;
  std::string output;
  const int rc = RunLoadtest("rate", {"--target=" + *address_, "--mode=rate", "--rate=10", "--count=20"}, &report,
                             &output);
  EXPECT_EQ(rc, 0) << output;
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  ExpectHealthy(report, 20, output);
  EXPECT_THAT(output, HasSubstr("| Plan |"));
  EXPECT_THAT(output, HasSubstr("sent "));  // progress on stderr
}

TEST_F(LoadtestProcessTest, CadenceModeSendsWhatTheScheduleHoldsForTheDuration) {
  ScheduleOptions o;
  o.mode = Mode::kCadence;
  o.drones = 2;
  o.speed = 2;
  o.duration_s = 3;
  const int64_t expected = ExpectedSends(o);
  ASSERT_GT(expected, 10);
  google::protobuf::Struct report;
  std::string output;
  const int rc = RunLoadtest("cadence", {"--target=" + *address_, "--mode=cadence", "--speed=2", "--duration_s=3"},
                             &report, &output);
  EXPECT_EQ(rc, 0) << output;
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  ExpectHealthy(report, expected, output);
}

TEST_F(LoadtestProcessTest, ClosedModeWithConcurrencyTwo) {
  google::protobuf::Struct report;
  std::string output;
  const int rc = RunLoadtest("closed", {"--target=" + *address_, "--mode=closed", "--concurrency=2", "--count=16"},
                             &report, &output);
  EXPECT_EQ(rc, 0) << output;
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  ExpectHealthy(report, 16, output);
  EXPECT_EQ(report.fields().at("run").struct_value().fields().at("concurrency").number_value(), 2);
}

TEST_F(LoadtestProcessTest, AnUnreachableTargetIsReportedAsUnavailable) {
  // A port nobody listens on: bound, then closed.
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);
  close(fd);
  google::protobuf::Struct report;
  std::string output;
  const auto start = std::chrono::steady_clock::now();
  const int rc = RunLoadtest("unreachable",
                             {"--target=127.0.0.1:" + std::to_string(port), "--mode=rate", "--rate=20", "--count=8",
                              "--deadline_ms=5000"},
                             &report, &output);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(15));
  EXPECT_EQ(rc, 3) << output;
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  const Fields& all = report.fields().at("rpcs").struct_value().fields().at("all").struct_value().fields();
  EXPECT_EQ(all.at("completed").number_value(), 8);
  EXPECT_EQ(all.at("ok").number_value(), 0);
  EXPECT_EQ(all.at("errors").number_value(), 8);
  EXPECT_EQ(all.at("codes").struct_value().fields().at("UNAVAILABLE").number_value(), 8) << output;
  EXPECT_TRUE(report.fields().at("first_error").struct_value().fields().contains("UNAVAILABLE"));
  EXPECT_THAT(output, HasSubstr("UNAVAILABLE"));
}

TEST_F(LoadtestProcessTest, BadUsageExitsTwo) {
  std::string output;
  EXPECT_EQ(testing::RunToExit(PREDRECON_LOADTEST_BIN, {"--target=127.0.0.1:1", "--recordings=x"},
                               std::chrono::seconds(10), &output),
            2);
  EXPECT_THAT(output, HasSubstr("count"));
  EXPECT_EQ(testing::RunToExit(PREDRECON_LOADTEST_BIN,
                               {"--target=127.0.0.1:1", "--recordings=" + *recording_, "--count=1", "--mode=burst"},
                               std::chrono::seconds(10), &output),
            2);
  EXPECT_EQ(testing::RunToExit(PREDRECON_LOADTEST_BIN,
                               {"--target=127.0.0.1:1", "--recordings=/nonexistent.prmission", "--count=1"},
                               std::chrono::seconds(10), &output),
            1);
  EXPECT_THAT(output, HasSubstr("NOT_FOUND"));
}

}  // namespace
}  // namespace predrecon::loadtest
