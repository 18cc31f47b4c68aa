// predrecon-server as a process: start-up line, health and reflection to a
// standard client, garbage input, SIGTERM -> exit 0, flag errors.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <regex>
#include <string>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/child_process.h"
#include "tests/support/grpc_probe.h"
#include "tests/support/http.h"

namespace predrecon {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;
using Serving = grpc::health::v1::HealthCheckResponse;

using testing::Child;
using testing::DrainOutput;
using testing::ReadUntil;
using testing::WaitExit;

Child Spawn(const std::vector<std::string>& args) { return testing::Spawn(PREDRECON_SERVER_BIN, args); }

TEST(ServerProcessTest, ServesHealthAndReflectionAndExitsZeroOnSigterm) {
  Child child = Spawn({"--listen=127.0.0.1:0", "--services=spm,planner", "--grace_period_s=2"});
  std::smatch m;
  const std::string out = ReadUntil(child.out, std::regex("listening on 127\\.0\\.0\\.1:(\\d+)"),
                                    std::chrono::seconds(20), &m);
  ASSERT_FALSE(m.empty()) << out;
  const std::string address = "127.0.0.1:" + m[1].str();
  auto channel = grpc::CreateChannel(address, grpc::InsecureChannelCredentials());
  EXPECT_EQ(testing::HealthStatus(channel, "predrecon.v1.SurfacePrediction"), Serving::SERVING);
  EXPECT_EQ(testing::HealthStatus(channel, "predrecon.v1.Planner"), Serving::SERVING);
  const auto names = testing::ReflectedServices(channel);
  EXPECT_THAT(names, Contains("predrecon.v1.SurfacePrediction"));
  EXPECT_THAT(names, Contains("predrecon.v1.Planner"));

  // Garbage on the wire does not take the process down.
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(std::stoi(m[1].str()));
  inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  const std::string junk(8192, '\xa5');
  (void)!write(fd, junk.data(), junk.size());
  close(fd);
  EXPECT_EQ(testing::HealthStatus(channel, "predrecon.v1.Planner"), Serving::SERVING);

  ASSERT_EQ(kill(child.pid, SIGTERM), 0);
  EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(15)), 0);
  EXPECT_THAT(DrainOutput(child.out), HasSubstr("stopped"));
  close(child.out);
}

TEST(ServerProcessTest, MetricsListenServesPrometheusText) {
  Child child = Spawn({"--listen=127.0.0.1:0", "--services=planner", "--metrics_listen=127.0.0.1:0"});
  std::smatch m;
  const std::string out =
      ReadUntil(child.out, std::regex("listening on (127\\.0\\.0\\.1:\\d+)[^\\n]*\\n[^\\n]*metrics on http://127\\.0\\.0\\.1:(\\d+)/metrics"),
                std::chrono::seconds(20), &m);
  ASSERT_FALSE(m.empty()) << out;
  auto channel = grpc::CreateChannel(m[1].str(), grpc::InsecureChannelCredentials());
  EXPECT_EQ(testing::HealthStatus(channel, "predrecon.v1.Planner"), Serving::SERVING);
  const std::string metrics = testing::HttpGet(std::stoi(m[2].str()), "/metrics");
  EXPECT_THAT(metrics, HasSubstr("200 OK"));
  EXPECT_THAT(metrics, HasSubstr("grpc_server_handled_total{grpc_service=\"grpc.health.v1.Health\",grpc_method=\"Check\","
                                 "grpc_code=\"OK\"} 1\n"));
  kill(child.pid, SIGTERM);
  EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(15)), 0);
  close(child.out);
}

TEST(ServerProcessTest, SigintAlsoStopsCleanly) {
  Child child = Spawn({"--listen=127.0.0.1:0", "--services=planner"});
  std::smatch m;
  const std::string out = ReadUntil(child.out, std::regex("listening on .* services=predrecon.v1.Planner\\n"),
                                    std::chrono::seconds(20), &m);
  ASSERT_FALSE(m.empty()) << out;
  kill(child.pid, SIGINT);
  EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(15)), 0);
  close(child.out);
}

TEST(ServerProcessTest, BadFlagsExitNonZeroWithAMessage) {
  Child child = Spawn({"--services=spm,teleporter"});
  std::smatch m;
  const std::string out = ReadUntil(child.out, std::regex("teleporter"), std::chrono::seconds(10), &m);
  EXPECT_FALSE(m.empty()) << out;
  EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(10)), 2);
  close(child.out);
}

TEST(ServerProcessTest, BadSpmWeightsExitOneWithAMessage) {
  const std::string path = "/tmp/server_process_test_bad_" + std::to_string(::getpid()) + ".weights";
  {
    FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fputs("not a weights file at all", f);
    std::fclose(f);
  }
  for (const std::string& weights : {path, std::string("/nonexistent/spm.weights")}) {
    Child child = Spawn({"--listen=127.0.0.1:0", "--services=spm", "--spm_weights=" + weights});
    std::smatch m;
    const std::string out = ReadUntil(child.out, std::regex("cannot start the SPM[^\\n]*\\n"),
                                      std::chrono::seconds(20), &m);
    ASSERT_FALSE(m.empty()) << out;
    EXPECT_THAT(m.str(), HasSubstr(weights));
    EXPECT_THAT(m.str(), HasSubstr(weights == path ? "DATA_LOSS" : "NOT_FOUND"));
    EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(10)), 1);
    close(child.out);
  }
  std::remove(path.c_str());

  Child child = Spawn({"--listen=127.0.0.1:0", "--spm_weights=" + path, "--spm_max_batch=0"});
  std::smatch m;
  const std::string out = ReadUntil(child.out, std::regex("spm_max_batch"), std::chrono::seconds(10), &m);
  EXPECT_FALSE(m.empty()) << out;
  EXPECT_EQ(WaitExit(child.pid, std::chrono::seconds(10)), 2);
  close(child.out);
}

TEST(ServerProcessTest, HelpDescribesTheFlags) {
  Child child = Spawn({"--help"});
  std::smatch m;
  const std::string out = ReadUntil(child.out, std::regex("grace_period_s"), std::chrono::seconds(10), &m);
  EXPECT_FALSE(m.empty()) << out;
  EXPECT_THAT(out, HasSubstr("--listen"));
  WaitExit(child.pid, std::chrono::seconds(10));
  close(child.out);
}

}  // namespace
}  // namespace predrecon
