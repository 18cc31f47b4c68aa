// Mutual TLS and per-drone bearer tokens (server/auth.h, core/grpc/channel_security.h;
// issue 15, item 4). The certificates are made here with openssl.
#include "server/auth.h"

#include <grpcpp/grpcpp.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/grpc/channel_security.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "planner_service/planner.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "server/server.h"
#include "tests/support/pki.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr char kDrone1Token[] = "drone1-token-0123456789abcdef";
constexpr char kDrone2Token[] = "drone2-token-fedcba9876543210";
constexpr char kStationToken[] = "station-token-aaaaaaaaaaaaaaaa";

// ---- the token file and the Authorizer, without gRPC ----

TEST(TokenFileTest, ParsesTokensDroneListsAndWildcards) {
  auto entries = ParseTokenFile(absl::StrCat("# a comment\n\n", kDrone1Token, "  drone-1\n", kDrone2Token,
                                             "\tdrone-2,drone-3   # two drones\n", kStationToken, " *\n"));
  ASSERT_TRUE(entries.ok()) << entries.status();
  ASSERT_EQ(entries->size(), 3u);
  EXPECT_EQ((*entries)[0].drone_ids, std::vector<std::string>{"drone-1"});
  EXPECT_EQ((*entries)[1].drone_ids, (std::vector<std::string>{"drone-2", "drone-3"}));
  EXPECT_TRUE((*entries)[2].all_drones);
}

TEST(TokenFileTest, ErrorsNameTheLineButNeverTheToken) {
  struct Case {
    std::string text, expected;
  };
  const Case cases[] = {
      {"short drone-1\n", "line 1: a token must be 16-256"},
      {absl::StrCat("# x\n", kDrone1Token, "\n"), "line 2: expected a token and its drone ids"},
      {absl::StrCat(kDrone1Token, " a b\n"), "line 1: expected a token"},
      {absl::StrCat(kDrone1Token, " drone-1\n", kDrone1Token, " drone-2\n"), "line 2: the token of an earlier line"},
      {absl::StrCat(kDrone1Token, " drone-1,,drone-2\n"), "line 1: drone ids are comma-separated"},
      {absl::StrCat(kDrone1Token, " drone-1,*\n"), "line 1: drone ids are comma-separated"},
      {"# nothing\n", "no tokens"},
  };
  for (const Case& c : cases) {
    auto entries = ParseTokenFile(c.text);
    ASSERT_FALSE(entries.ok()) << c.text;
    EXPECT_EQ(entries.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(entries.status().message()), HasSubstr(c.expected));
    EXPECT_THAT(std::string(entries.status().message()), Not(HasSubstr(kDrone1Token)));
  }
}

Authorizer MakeAuthorizer() {
  auto entries = ParseTokenFile(
      absl::StrCat(kDrone1Token, " drone-1\n", kDrone2Token, " drone-2,drone-3\n", kStationToken, " *\n"));
  EXPECT_TRUE(entries.ok());
  return Authorizer(*entries);
}

std::string Bearer(const std::string& token) { return absl::StrCat(kBearerPrefix, token); }

TEST(AuthorizerTest, ATokenActsOnlyForItsDrones) {
  const Authorizer auth = MakeAuthorizer();
  EXPECT_TRUE(auth.Authorize(Bearer(kDrone1Token), "drone-1").ok());
  EXPECT_TRUE(auth.Authorize(Bearer(kDrone2Token), "drone-3").ok());
  EXPECT_TRUE(auth.Authorize(Bearer(kStationToken), "any-drone").ok());
  const absl::Status cross = auth.Authorize(Bearer(kDrone1Token), "drone-2");
  EXPECT_EQ(cross.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_THAT(std::string(cross.message()), HasSubstr("drone_id"));
  EXPECT_THAT(std::string(cross.message()), Not(HasSubstr(kDrone1Token)));
}

TEST(AuthorizerTest, MissingMalformedOrUnknownTokensAreUnauthenticated) {
  const Authorizer auth = MakeAuthorizer();
  for (const std::string& header : {std::string(), std::string(kDrone1Token), std::string("Basic abc"),
                                    Bearer("drone1-token-0123456789abcdeX"), Bearer("drone1-token-0123456789abcde"),
                                    Bearer(absl::StrCat(kDrone1Token, "0")), Bearer("")}) {
    const absl::Status s = auth.Authorize(header, "drone-1");
    EXPECT_EQ(s.code(), absl::StatusCode::kUnauthenticated) << "header \"" << header << "\"";
    EXPECT_EQ(auth.Authenticate(header).code(), absl::StatusCode::kUnauthenticated);
  }
  EXPECT_TRUE(auth.Authenticate(Bearer(kDrone2Token)).ok());
}

class CountingPlanner : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& input, const StopCondition&) override {
    ++calls_;
    v1::PlanResponse r;
    r.set_status(v1::PLAN_STATUS_OK);
    r.set_message(absl::StrCat("planned for ", input.drone_id));
    return r;
  }
  int calls() const { return calls_.load(); }

 private:
  std::atomic<int> calls_{0};
};

class AuthServerTest : public ::testing::Test {
 protected:
  // One set of certificates for the suite.
  static void SetUpTestSuite() {
    if (std::system("command -v openssl >/dev/null 2>&1") == 0) pki_ = new testing::Pki();
  }
  static void TearDownTestSuite() {
    delete pki_;
    pki_ = nullptr;
  }
  void SetUp() override {
    if (pki_ == nullptr) GTEST_SKIP() << "no openssl to make certificates";
    ASSERT_TRUE(pki_->ok()) << "openssl failed: see " << pki_->Path("openssl.log");
    tokens_ = pki_->Write("tokens", absl::StrCat(kDrone1Token, " drone-1\n", kStationToken, " *\n"));
  }

  ServerOptions SecureOptions() const {
    ServerOptions o;
    o.listen = "127.0.0.1:0";
    o.enable_spm = false;
    o.tls_cert_file = pki_->Path("server.pem");
    o.tls_key_file = pki_->Path("server.key");
    o.tls_client_ca_file = pki_->Path("ca.pem");
    o.token_file = tokens_;
    return o;
  }

  std::unique_ptr<PredreconServer> Start(const ServerOptions& options) {
    ServerBackends backends;
    backends.planner = &planner_;
    auto server = PredreconServer::Start(options, backends);
    EXPECT_TRUE(server.ok()) << server.status();
    return server.ok() ? std::move(*server) : nullptr;
  }

  ChannelSecurity Client(const std::string& token_name, bool client_cert = true, const std::string& cert = "client") {
    ChannelSecurity s;
    s.tls_ca_file = pki_->Path("ca.pem");
    if (client_cert) {
      s.tls_cert_file = pki_->Path(cert + ".pem");
      s.tls_key_file = pki_->Path(cert + ".key");
    }
    if (token_name == "drone1") s.token_file = pki_->Write("drone1.token", kDrone1Token);
    if (token_name == "station") s.token_file = pki_->Write("station.token", kStationToken);
    if (token_name == "unknown") s.token_file = pki_->Write("unknown.token", "unknown-token-000000000000");
    return s;
  }

  // The server's address by name, so the certificate's DNS:localhost matches.
  static std::string Target(const PredreconServer& server) { return absl::StrCat("localhost:", server.port()); }

  grpc::Status Plan(const PredreconServer& server, const ChannelSecurity& security, const std::string& drone_id) {
    auto creds = MakeChannelCredentials(security);
    EXPECT_TRUE(creds.ok()) << creds.status();
    auto stub = v1::Planner::NewStub(grpc::CreateChannel(Target(server), *creds));
    v1::PlanRequest request = testing::ValidPlanRequest();
    request.set_drone_id(drone_id);
    v1::PlanResponse response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return stub->Plan(&context, request, &response);
  }

  grpc::Status Health(const PredreconServer& server, const ChannelSecurity& security) {
    auto creds = MakeChannelCredentials(security);
    EXPECT_TRUE(creds.ok()) << creds.status();
    auto stub = grpc::health::v1::Health::NewStub(grpc::CreateChannel(Target(server), *creds));
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return stub->Check(&context, request, &response);
  }

  static testing::Pki* pki_;
  std::string tokens_;
  CountingPlanner planner_;
};

testing::Pki* AuthServerTest::pki_ = nullptr;

TEST_F(AuthServerTest, OwnTokenPlansOthersAreRefusedBeforeThePlanner) {
  auto server = Start(SecureOptions());
  ASSERT_NE(server, nullptr);
  EXPECT_TRUE(Plan(*server, Client("drone1"), "drone-1").ok());
  EXPECT_TRUE(Plan(*server, Client("station"), "drone-7").ok());
  EXPECT_EQ(planner_.calls(), 2);

  const grpc::Status cross = Plan(*server, Client("drone1"), "drone-2");
  EXPECT_EQ(cross.error_code(), grpc::StatusCode::PERMISSION_DENIED) << cross.error_message();
  EXPECT_THAT(cross.error_message(), HasSubstr("drone_id"));
  const grpc::Status none = Plan(*server, Client(""), "drone-1");
  EXPECT_EQ(none.error_code(), grpc::StatusCode::UNAUTHENTICATED) << none.error_message();
  const grpc::Status unknown = Plan(*server, Client("unknown"), "drone-1");
  EXPECT_EQ(unknown.error_code(), grpc::StatusCode::UNAUTHENTICATED) << unknown.error_message();
  for (const grpc::Status& s : {cross, none, unknown}) {
    EXPECT_THAT(s.error_message(), Not(HasSubstr("token-0")));
  }
  EXPECT_EQ(planner_.calls(), 2);  // the refused calls never reached it
}

TEST_F(AuthServerTest, MutualTlsRefusesClientsWithoutATrustedCertificate) {
  auto server = Start(SecureOptions());
  ASSERT_NE(server, nullptr);
  // The right token, but no client certificate, or one from another CA: no handshake.
  EXPECT_EQ(Plan(*server, Client("drone1", /*client_cert=*/false), "drone-1").error_code(),
            grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(Plan(*server, Client("drone1", true, "rogue_client"), "drone-1").error_code(),
            grpc::StatusCode::UNAVAILABLE);
  // Plaintext to a TLS port: no answer either.
  auto plain = v1::Planner::NewStub(grpc::CreateChannel(Target(*server), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  v1::PlanResponse response;
  EXPECT_EQ(plain->Plan(&context, testing::ValidPlanRequest(), &response).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(planner_.calls(), 0);
}

TEST_F(AuthServerTest, HealthIsOpenOrClosedByOption) {
  auto open = Start(SecureOptions());
  ASSERT_NE(open, nullptr);
  EXPECT_TRUE(Health(*open, Client("")).ok());
  open->Shutdown(absl::ZeroDuration());

  ServerOptions closed_options = SecureOptions();
  closed_options.open_health = false;
  auto closed = Start(closed_options);
  ASSERT_NE(closed, nullptr);
  EXPECT_EQ(Health(*closed, Client("")).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(Health(*closed, Client("drone1")).ok());
}

TEST_F(AuthServerTest, ReloadingTheTokenFileRotatesTokensAndABadFileKeepsThem) {
  auto server = Start(SecureOptions());
  ASSERT_NE(server, nullptr);
  ASSERT_TRUE(Plan(*server, Client("drone1"), "drone-1").ok());
  // Rotate: drone-1's old token goes, the station's now acts for drone-1 only.
  pki_->Write("tokens", absl::StrCat(kStationToken, " drone-1\n"));
  ASSERT_TRUE(server->ReloadTokens().ok());
  EXPECT_EQ(Plan(*server, Client("drone1"), "drone-1").error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(Plan(*server, Client("station"), "drone-1").ok());
  EXPECT_EQ(Plan(*server, Client("station"), "drone-7").error_code(), grpc::StatusCode::PERMISSION_DENIED);
  // A file that does not parse: an error naming the file, and the tokens stay.
  pki_->Write("tokens", "garbage\n");
  const absl::Status bad = server->ReloadTokens();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.message()), HasSubstr(tokens_));
  EXPECT_TRUE(Plan(*server, Client("station"), "drone-1").ok());
}

TEST_F(AuthServerTest, MisconfigurationIsAClearError) {
  ServerOptions plaintext_tokens = SecureOptions();
  plaintext_tokens.tls_cert_file.clear();
  plaintext_tokens.tls_key_file.clear();
  plaintext_tokens.tls_client_ca_file.clear();
  EXPECT_THAT(std::string(plaintext_tokens.Validate().message()), HasSubstr("token_file: bearer tokens need TLS"));
  ServerOptions missing = SecureOptions();
  missing.token_file = pki_->Path("no_such_file");
  auto started = PredreconServer::Start(missing, {});
  ASSERT_FALSE(started.ok());
  EXPECT_EQ(started.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(started.status().message()), HasSubstr("no_such_file"));

  ChannelSecurity token_in_plaintext;
  token_in_plaintext.token_file = pki_->Path("x");
  EXPECT_THAT(std::string(token_in_plaintext.Validate().message()), HasSubstr("token_file"));
  ChannelSecurity cert_without_key;
  cert_without_key.tls_ca_file = pki_->Path("ca.pem");
  cert_without_key.tls_cert_file = pki_->Path("client.pem");
  EXPECT_THAT(std::string(cert_without_key.Validate().message()), HasSubstr("tls_cert, tls_key"));
  ChannelSecurity not_pem;
  not_pem.tls_ca_file = pki_->Write("not.pem", "hello");
  auto creds = MakeChannelCredentials(not_pem);
  ASSERT_FALSE(creds.ok());
  EXPECT_THAT(std::string(creds.status().message()), HasSubstr("not a PEM file"));
}

TEST(ClientTokenTest, TheFirstNonCommentLineIsTheToken) {
  const std::string path = (std::filesystem::temp_directory_path() / absl::StrCat("token_", getpid())).string();
  std::ofstream(path) << "# drone-1's token\n\n  " << kDrone1Token << "  \n";
  auto token = ReadClientToken(path);
  ASSERT_TRUE(token.ok()) << token.status();
  EXPECT_EQ(*token, kDrone1Token);
  std::ofstream(path) << "# nothing\n";
  EXPECT_EQ(ReadClientToken(path).status().code(), absl::StatusCode::kInvalidArgument);
  std::filesystem::remove(path);
  EXPECT_EQ(ReadClientToken(path).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace predrecon
