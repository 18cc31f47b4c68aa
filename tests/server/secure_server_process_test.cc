// predrecon-server as a process with mutual TLS and per-drone tokens
// (docs/security.md): strangers are refused, SIGHUP rotates the tokens,
// reflection and health close by flag, and the clients' --tls_ca / --tls_cert
// / --tls_key / --token_file flags reach it (predrecon-replan,
// predrecon-loadtest). Certificates are made with openssl.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <regex>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "core/grpc/channel_security.h"
#include "core/recorded_mission.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "tests/support/child_process.h"
#include "tests/support/grpc_probe.h"
#include "tests/support/pki.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::Not;

constexpr char kOldToken[] = "drone1-old-token-0123456789";
constexpr char kNewToken[] = "drone1-new-token-9876543210";
constexpr char kLoadToken[] = "loadtest-token-abcdefabcdef";

std::shared_ptr<grpc::Channel> Connect(const std::string& address, const ChannelSecurity& security) {
  auto creds = MakeChannelCredentials(security);
  EXPECT_TRUE(creds.ok()) << creds.status();
  return grpc::CreateChannel(address, *creds);
}

grpc::Status PlanAs(const std::shared_ptr<grpc::Channel>& channel, const std::string& drone_id) {
  auto stub = v1::Planner::NewStub(channel);
  v1::PlanRequest request = testing::ValidPlanRequest();
  request.set_drone_id(drone_id);
  v1::PlanResponse response;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  return stub->Plan(&context, request, &response);
}

TEST(SecureServerProcessTest, RefusesStrangersRotatesTokensOnSighupAndTheClientsConnect) {
  if (std::system("command -v openssl >/dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl to make certificates";
  testing::Pki pki;
  ASSERT_TRUE(pki.ok()) << "openssl failed: see " << pki.Path("openssl.log");
  const std::string tokens =
      pki.Write("tokens", absl::StrCat(kOldToken, " drone-1\n", kLoadToken, " loadtest-drone-0,drone-1\n"));

  testing::Child child = testing::Spawn(
      PREDRECON_SERVER_BIN,
      {"--listen=127.0.0.1:0", "--services=planner", "--tls_cert=" + pki.Path("server.pem"),
       "--tls_key=" + pki.Path("server.key"), "--tls_client_ca=" + pki.Path("ca.pem"), "--token_file=" + tokens,
       "--open_health=false", "--open_reflection=false"});
  std::smatch m;
  std::string out = testing::ReadUntil(child.out, std::regex("listening on 127\\.0\\.0\\.1:(\\d+)"),
                                       std::chrono::seconds(20), &m);
  ASSERT_FALSE(m.empty()) << out;
  const std::string address = "localhost:" + m[1].str();

  ChannelSecurity drone;
  drone.tls_ca_file = pki.Path("ca.pem");
  drone.tls_cert_file = pki.Path("client.pem");
  drone.tls_key_file = pki.Path("client.key");
  drone.token_file = pki.Write("old.token", kOldToken);
  ChannelSecurity anonymous = drone;
  anonymous.token_file.clear();

  const auto with_token = Connect(address, drone);
  EXPECT_TRUE(PlanAs(with_token, "drone-1").ok());
  EXPECT_EQ(PlanAs(with_token, "drone-2").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  const auto without = Connect(address, anonymous);
  EXPECT_EQ(PlanAs(without, "drone-1").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::Status health;
  EXPECT_EQ(testing::HealthStatus(without, "", &health), -1);
  EXPECT_EQ(health.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(testing::HealthStatus(with_token, ""), grpc::health::v1::HealthCheckResponse::SERVING);
  EXPECT_THAT(testing::ReflectedServices(with_token), IsEmpty());  // --open_reflection=false: not served

  // Rotate drone-1's token: the old one is refused, the new one plans.
  pki.Write("tokens", absl::StrCat(kNewToken, " drone-1\n", kLoadToken, " loadtest-drone-0,drone-1\n"));
  ASSERT_EQ(kill(child.pid, SIGHUP), 0);
  out = testing::ReadUntil(child.out, std::regex("SIGHUP: reloaded"), std::chrono::seconds(10), &m);
  ASSERT_FALSE(m.empty()) << out;
  EXPECT_EQ(PlanAs(Connect(address, drone), "drone-1").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  ChannelSecurity rotated = drone;
  rotated.token_file = pki.Write("new.token", kNewToken);
  EXPECT_TRUE(PlanAs(Connect(address, rotated), "drone-1").ok());
  // A token file that does not parse on SIGHUP: said so, the tokens stay.
  pki.Write("tokens", "not a token file\n");
  ASSERT_EQ(kill(child.pid, SIGHUP), 0);
  out = testing::ReadUntil(child.out, std::regex("the tokens in force stay"), std::chrono::seconds(10), &m);
  ASSERT_FALSE(m.empty()) << out;
  EXPECT_TRUE(PlanAs(Connect(address, rotated), "drone-1").ok());

  // The command-line clients with the same four flags.
  const std::string recording = pki.Path("tiny.prmission");
  {
    v1::RecordedMissionHeader header;
    header.set_scene("small test map");
    auto writer = RecordedMissionWriter::Create(recording, header);
    ASSERT_TRUE(writer.ok());
    v1::RecordedPlanningCycle c;
    c.set_time_s(20);
    *c.mutable_plan_request() = testing::ValidPlanRequest();  // drone-1
    ASSERT_TRUE((*writer)->Append(c).ok());
    ASSERT_TRUE((*writer)->Close().ok());
  }
  const std::string load_token = pki.Write("load.token", kLoadToken);
  const auto replan = [&](const std::string& token_file) {
    return std::vector<std::string>{"--recording=" + recording,          "--planner=" + address,
                                    "--out=" + pki.Path("replan"),       "--token_file=" + token_file,
                                    "--tls_ca=" + pki.Path("ca.pem"),    "--tls_cert=" + pki.Path("client.pem"),
                                    "--tls_key=" + pki.Path("client.key")};
  };
  std::string output;
  EXPECT_EQ(testing::RunToExit(PREDRECON_REPLAN_BIN, replan(load_token), std::chrono::seconds(60), &output), 0)
      << output;
  EXPECT_THAT(output, Not(HasSubstr(kLoadToken)));
  const std::string stranger = pki.Write("stranger.token", "stranger-token-000000000000");
  EXPECT_NE(testing::RunToExit(PREDRECON_REPLAN_BIN, replan(stranger), std::chrono::seconds(60), &output), 0);
  EXPECT_THAT(output, HasSubstr("UNAUTHENTICATED"));

  std::vector<std::string> load = {"--target=" + address, "--recordings=" + recording, "--drones=1",
                                   "--mode=closed", "--count=3", "--rpcs=plan", "--progress_period_s=0",
                                   "--out=" + pki.Path("load"), "--token_file=" + load_token,
                                   "--tls_ca=" + pki.Path("ca.pem"), "--tls_cert=" + pki.Path("client.pem"),
                                   "--tls_key=" + pki.Path("client.key")};
  EXPECT_EQ(testing::RunToExit(PREDRECON_LOADTEST_BIN, load, std::chrono::seconds(60), &output), 0) << output;

  ASSERT_EQ(kill(child.pid, SIGTERM), 0);
  EXPECT_EQ(testing::WaitExit(child.pid, std::chrono::seconds(15)), 0);
  close(child.out);
}

}  // namespace
}  // namespace predrecon
