// Integration tests of predrecon-server's hosting library over TCP on
// 127.0.0.1: health, reflection, validation, garbage, deadlines, shutdown.
#include "server/server.h"

#include <arpa/inet.h>
#include <grpcpp/generic/generic_stub.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <future>
#include <random>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/synchronization/notification.h"
#include "core/proto_convert.h"
#include "core/tsan_annotations.h"
#include "planner_service/planner.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "spm_service/surface_predictor.h"
#include "tests/support/grpc_probe.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::Contains;
using ::testing::HasSubstr;
using ::testing::StartsWith;
using testing::HealthStatus;
using testing::ReflectedServices;
using testing::ValidPlanRequest;
using testing::ValidPredictRequest;
using Serving = grpc::health::v1::HealthCheckResponse;

// Echoes the input as the prediction.
class EchoPredictor : public spm::SurfacePredictor {
 public:
  absl::StatusOr<spm::Prediction> Predict(const spm::PredictionInput& input, const StopCondition&) override {
    spm::Prediction p;
    p.predicted_surface = input.partial_surface;
    p.input_points = input.partial_surface.size();
    p.scale_m = 14.0;
    return p;
  }
  absl::StatusOr<spm::ModelDescription> Describe() const override {
    spm::ModelDescription d;
    d.model_id = "echo";
    d.model_version = "1";
    return d;
  }
};

// Takes `work` to plan unless stopped first; records that a call started.
class SlowPlanner : public planner::Planner {
 public:
  explicit SlowPlanner(absl::Duration work) : work_(work) {}
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& input, const StopCondition& stop) override {
    started_.Notify();
    const absl::Time end = absl::Now() + work_;
    while (absl::Now() < end) {
      if (absl::Status s = stop.Check("planning"); !s.ok()) {
        stop_code_ = s.code();
        stopped_early_ = true;
        stopped_.Notify();
        return s;
      }
      absl::SleepFor(absl::Milliseconds(5));
    }
    v1::PlanResponse r;
    r.set_status(v1::PLAN_STATUS_OK);
    r.set_message(absl::StrCat("planned for ", input.drone_id, " yaw ", input.pose.yaw_rad));
    return r;
  }
  void WaitStarted() { started_.WaitForNotification(); }
  bool stopped_early() const { return stopped_early_; }
  // True when the plan stopped early within `timeout`.
  bool WaitStopped(absl::Duration timeout) { return stopped_.WaitForNotificationWithTimeout(timeout); }
  absl::StatusCode stop_code() const { return stop_code_; }

 private:
  absl::Duration work_;
  absl::Notification started_, stopped_;
  std::atomic<absl::StatusCode> stop_code_{absl::StatusCode::kOk};
  std::atomic<bool> stopped_early_{false};
};

ServerOptions LoopbackOptions() {
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.max_receive_message_bytes = 4 << 20;
  return o;
}

std::shared_ptr<grpc::Channel> Connect(const PredreconServer& server) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(64 << 20);
  return grpc::CreateCustomChannel(server.address(), grpc::InsecureChannelCredentials(), args);
}

void SetDeadline(grpc::ClientContext* ctx, std::chrono::milliseconds ms = std::chrono::seconds(10)) {
  ctx->set_deadline(std::chrono::system_clock::now() + ms);
}

TEST(ServerTest, BindsAFreePortAndReportsHealthPerService) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok()) << server.status();
  EXPECT_GT((*server)->port(), 0);
  EXPECT_THAT((*server)->address(), StartsWith("127.0.0.1:"));
  auto channel = Connect(**server);
  EXPECT_EQ(HealthStatus(channel, ""), Serving::SERVING);
  EXPECT_EQ(HealthStatus(channel, kSurfacePredictionServiceName), Serving::SERVING);
  EXPECT_EQ(HealthStatus(channel, kPlannerServiceName), Serving::SERVING);
  grpc::Status error;
  EXPECT_EQ(HealthStatus(channel, "no.such.Service", &error), -1);
  EXPECT_EQ(error.error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(ServerTest, HostsOnlyTheServicesAsked) {
  ServerOptions o = LoopbackOptions();
  ASSERT_TRUE(ParseServiceList("planner", &o).ok());
  auto server = PredreconServer::Start(o);
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  EXPECT_EQ(HealthStatus(channel, kPlannerServiceName), Serving::SERVING);
  EXPECT_EQ(HealthStatus(channel, kSurfacePredictionServiceName), -1);
  auto stub = v1::SurfacePrediction::NewStub(channel);
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::PredictResponse response;
  EXPECT_EQ(stub->Predict(&ctx, ValidPredictRequest(), &response).error_code(), grpc::StatusCode::UNIMPLEMENTED);
}

TEST(ServerTest, ParseServiceListRejectsUnknownNames) {
  ServerOptions o;
  EXPECT_THAT(ParseServiceList("spm,mapper", &o).message(), HasSubstr("mapper"));
  EXPECT_FALSE(ParseServiceList("", &o).ok());
  EXPECT_TRUE(ParseServiceList(" spm , planner ", &o).ok());
  EXPECT_TRUE(o.enable_spm && o.enable_planner);
}

TEST(ServerTest, BadOptionsAndBusyPortAreErrors) {
  ServerOptions o = LoopbackOptions();
  o.listen = "no-port";
  EXPECT_EQ(PredreconServer::Start(o).status().code(), absl::StatusCode::kInvalidArgument);
  o = LoopbackOptions();
  o.planner_cache_drones = -1;
  EXPECT_THAT(std::string(PredreconServer::Start(o).status().message()), StartsWith("planner_cache_drones:"));
  auto first = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(first.ok());
  o = LoopbackOptions();
  o.listen = (*first)->address();
  EXPECT_EQ(PredreconServer::Start(o).status().code(), absl::StatusCode::kUnavailable);
}

TEST(ServerTest, ReflectionListsBothServices) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  const auto names = ReflectedServices(channel);
  EXPECT_THAT(names, Contains(kSurfacePredictionServiceName));
  EXPECT_THAT(names, Contains(kPlannerServiceName));
  EXPECT_THAT(names, Contains("grpc.health.v1.Health"));
  EXPECT_TRUE(testing::ReflectionKnowsSymbol(channel, "predrecon.v1.PlanRequest"));
}

TEST(ServerTest, InvalidRequestsGetInvalidArgumentNamingTheField) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  auto spm_stub = v1::SurfacePrediction::NewStub(channel);
  auto planner_stub = v1::Planner::NewStub(channel);

  v1::PredictRequest predict = ValidPredictRequest();
  predict.mutable_partial_surface()->mutable_xyz_f32le()->append("xyz");
  grpc::ClientContext c1;
  SetDeadline(&c1);
  v1::PredictResponse predicted;
  grpc::Status s = spm_stub->Predict(&c1, predict, &predicted);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("partial_surface.xyz_f32le:"));

  v1::PlanRequest plan = ValidPlanRequest();
  (*plan.mutable_map()->mutable_payload())[0] ^= 0x7f;
  grpc::ClientContext c2;
  SetDeadline(&c2);
  v1::PlanResponse planned;
  s = planner_stub->Plan(&c2, plan, &planned);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("map.payload:"));

  plan = ValidPlanRequest();
  plan.mutable_config()->mutable_limits()->set_max_yaw_rate_radps(-1);
  grpc::ClientContext c3;
  SetDeadline(&c3);
  s = planner_stub->Plan(&c3, plan, &planned);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("config.limits.max_yaw_rate_radps:"));
}

TEST(ServerTest, PlansWithTheHierarchicalPlannerAndSaysTheSpmIsMissing) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  grpc::ClientContext c1;
  SetDeadline(&c1);
  v1::PlanResponse planned;
  grpc::Status s = v1::Planner::NewStub(channel)->Plan(&c1, ValidPlanRequest(), &planned);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(planned.request_id(), "req-2");
  EXPECT_NE(planned.status(), v1::PLAN_STATUS_UNSPECIFIED);
  EXPECT_FALSE(planned.message().empty());
  EXPECT_GT(planned.timings().total_ms(), 0.0);
  // The parts of the call outside the planner's stages are timed too, and
  // the stages add up to no more than the whole.
  const v1::PlannerTimings& t = planned.timings();
  EXPECT_GT(t.validate_ms(), 0.0);
  EXPECT_GT(t.decode_ms(), 0.0);
  EXPECT_GT(t.map_sync_ms(), 0.0);
  EXPECT_LE(t.validate_ms() + t.decode_ms() + t.map_sync_ms() + t.uncovered_ms() + t.ghpr_ms() + t.clustering_ms() +
                t.viewpoints_ms() + t.cost_matrix_ms() + t.atsp_ms() + t.local_ms() + t.trajectory_ms(),
            t.total_ms());
  grpc::ClientContext c2;
  SetDeadline(&c2);
  v1::ModelInfo info;
  s = v1::SurfacePrediction::NewStub(channel)->GetModelInfo(&c2, v1::GetModelInfoRequest(), &info);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNIMPLEMENTED);
}

TEST(ServerTest, AdaptersConvertBothWays) {
  EchoPredictor predictor;
  SlowPlanner planner(absl::ZeroDuration());
  auto server = PredreconServer::Start(LoopbackOptions(), {&predictor, &planner});
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);

  const v1::PredictRequest request = ValidPredictRequest();
  grpc::ClientContext c1;
  SetDeadline(&c1);
  v1::PredictResponse predicted;
  ASSERT_TRUE(v1::SurfacePrediction::NewStub(channel)->Predict(&c1, request, &predicted).ok());
  EXPECT_EQ(predicted.request_id(), "req-1");
  EXPECT_EQ(predicted.predicted_surface().xyz_f32le(), request.partial_surface().xyz_f32le());
  EXPECT_EQ(predicted.input_points(), 64u);
  EXPECT_EQ(predicted.model_id(), "echo");
  EXPECT_GT(predicted.timings().total_ms(), 0.0);

  grpc::ClientContext c2;
  SetDeadline(&c2);
  v1::PlanResponse planned;
  ASSERT_TRUE(v1::Planner::NewStub(channel)->Plan(&c2, ValidPlanRequest(), &planned).ok());
  EXPECT_EQ(planned.request_id(), "req-2");
  EXPECT_THAT(planned.message(), HasSubstr("drone-1 yaw -2.28"));  // 4.0 rad normalised
  EXPECT_GT(planned.timings().total_ms(), 0.0);
}

TEST(ServerTest, InProcessChannelReachesTheSameServices) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  EXPECT_EQ(HealthStatus((*server)->InProcessChannel(), kPlannerServiceName), Serving::SERVING);
}

// A raw TCP connection to the loopback port, or -1.
int ConnectTcp(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  inet_pton(AF_INET, "127.0.0.1", &addr.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

TEST(ServerTest, SurvivesGarbage) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  std::mt19937 rng(5);

  // 1. Random bytes on a raw TCP connection (not even HTTP/2).
  for (int round = 0; round < 5; ++round) {
    const int fd = ConnectTcp((*server)->port());
    ASSERT_GE(fd, 0);
    std::string junk(4096, '\0');
    for (char& c : junk) c = static_cast<char>(rng());
    if (round == 0) junk.replace(0, 24, "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n");  // a valid preface, then junk
    (void)!write(fd, junk.data(), junk.size());
    close(fd);
  }

  // 2. Random bytes as the payload of real gRPC calls to every method.
  grpc::GenericStub generic(channel);
  for (const char* method : {"/predrecon.v1.Planner/Plan", "/predrecon.v1.SurfacePrediction/Predict"}) {
    for (int round = 0; round < 20; ++round) {
      std::string junk(1 + rng() % 2000, '\0');
      for (char& c : junk) c = static_cast<char>(rng());
      grpc::Slice slice(junk);
      grpc::ByteBuffer request(&slice, 1), response;
      grpc::ClientContext ctx;
      SetDeadline(&ctx);
      std::promise<grpc::Status> done;
      TsanHandOff(&done);  // the callback runs on one of gRPC's threads
      generic.UnaryCall(&ctx, method, grpc::StubOptions(), &request, &response, [&done](grpc::Status s) {
        TsanReceive(&done);
        done.set_value(s);
      });
      const grpc::Status s = done.get_future().get();
      // Undecodable bytes fail to parse (gRPC answers INTERNAL); bytes that
      // happen to parse fail validation. Never OK, never a hang.
      EXPECT_FALSE(s.ok()) << method;
      EXPECT_NE(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << method;
    }
  }

  // 3. A request over the receive limit.
  v1::PredictRequest big = ValidPredictRequest();
  big.mutable_partial_surface()->mutable_xyz_f32le()->assign(5 << 20, '\0');
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  v1::PredictResponse response;
  EXPECT_EQ(v1::SurfacePrediction::NewStub(channel)->Predict(&ctx, big, &response).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);

  // Still serving, and still answering real calls.
  EXPECT_EQ(HealthStatus(Connect(**server), kPlannerServiceName), Serving::SERVING);
  grpc::ClientContext ok_ctx;
  SetDeadline(&ok_ctx);
  v1::PlanResponse planned;
  EXPECT_TRUE(v1::Planner::NewStub(channel)->Plan(&ok_ctx, ValidPlanRequest(), &planned).ok());
}

// A client that connects and never speaks (or stalls in the handshake) does
// not hold the connection: it is closed after handshake_timeout, and the
// server goes on serving.
TEST(ServerTest, AStalledConnectionIsClosedAfterTheHandshakeTimeout) {
  ServerOptions options = LoopbackOptions();
  options.handshake_timeout = absl::Seconds(1);
  auto server = PredreconServer::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  for (const bool with_preface : {false, true}) {
    const int fd = ConnectTcp((*server)->port());
    ASSERT_GE(fd, 0);
    // Half a preface, then silence.
    if (with_preface) (void)!write(fd, "PRI * HTTP/2.0\r\n", 16);
    timeval tv{};
    tv.tv_sec = 10;
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    const auto start = std::chrono::steady_clock::now();
    char buf[256];
    ssize_t n = 0;
    while ((n = read(fd, buf, sizeof(buf))) > 0) {  // whatever the server sends before it closes
    }
    const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    close(fd);
    EXPECT_EQ(n, 0) << "the server did not close the stalled connection (errno " << errno << ")";
    EXPECT_LT(waited_s, 5.0);
    EXPECT_GT(waited_s, 0.5);
  }
  EXPECT_EQ(HealthStatus(Connect(**server), kPlannerServiceName), Serving::SERVING);
  ServerOptions bad = LoopbackOptions();
  bad.handshake_timeout = absl::ZeroDuration();
  EXPECT_THAT(std::string(bad.Validate().message()), ::testing::HasSubstr("handshake_timeout"));
}

// The reduced crash of issue 15: one predicted point moved to x = -4.58e11 m
// took the server down (SIGSEGV); at -1e6 m Plan outlasted a 20 s deadline.
// Both are INVALID_ARGUMENT now, and the server keeps serving.
TEST(ServerTest, AFarAwayPredictedPointIsRefusedAndTheServerLives) {
  auto server = PredreconServer::Start(LoopbackOptions());
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  auto stub = v1::Planner::NewStub(channel);
  for (float far : {-4.58e11f, -1.0e6f}) {
    v1::PlanRequest plan = ValidPlanRequest();
    std::memcpy(plan.mutable_predicted_surface()->mutable_xyz_f32le()->data() + 12 * 3, &far, 4);
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::PlanResponse planned;
    const absl::Time start = absl::Now();
    const grpc::Status s = stub->Plan(&ctx, plan, &planned);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << far;
    EXPECT_THAT(s.error_message(), StartsWith("predicted_surface.xyz_f32le: point 3: x = "));
    EXPECT_LT(absl::Now() - start, absl::Seconds(2));
  }
  EXPECT_EQ(HealthStatus(Connect(**server), kPlannerServiceName), Serving::SERVING);
  grpc::ClientContext ok_ctx;
  SetDeadline(&ok_ctx);
  v1::PlanResponse planned;
  EXPECT_TRUE(stub->Plan(&ok_ctx, ValidPlanRequest(), &planned).ok());
}

TEST(ServerTest, DeadlineIsHonoured) {
  SlowPlanner planner(absl::Seconds(30));
  auto server = PredreconServer::Start(LoopbackOptions(), {nullptr, &planner});
  ASSERT_TRUE(server.ok());
  grpc::ClientContext ctx;
  SetDeadline(&ctx, std::chrono::milliseconds(200));
  v1::PlanResponse planned;
  const absl::Time start = absl::Now();
  const grpc::Status s = v1::Planner::NewStub(Connect(**server))->Plan(&ctx, ValidPlanRequest(), &planned);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_LT(absl::Now() - start, absl::Seconds(5));
  (*server)->Shutdown(absl::Seconds(5));  // returns once the planner has noticed
  EXPECT_TRUE(planner.stopped_early());
}

TEST(ServerTest, ExpiredDeadlineNeverReachesThePlanner) {
  SlowPlanner planner(absl::Seconds(30));
  auto server = PredreconServer::Start(LoopbackOptions(), {nullptr, &planner});
  ASSERT_TRUE(server.ok());
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
  v1::PlanResponse planned;
  EXPECT_EQ(v1::Planner::NewStub(Connect(**server))->Plan(&ctx, ValidPlanRequest(), &planned).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
}

TEST(ServerTest, GracefulShutdownDrainsACallInFlight) {
  SlowPlanner planner(absl::Milliseconds(600));
  auto server = PredreconServer::Start(LoopbackOptions(), {nullptr, &planner});
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);

  // A health watcher sees NOT_SERVING when the shutdown begins.
  auto health = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext watch_ctx;
  SetDeadline(&watch_ctx);
  grpc::health::v1::HealthCheckRequest watch_request;
  watch_request.set_service(kPlannerServiceName);
  auto watch = health->Watch(&watch_ctx, watch_request);
  grpc::health::v1::HealthCheckResponse update;
  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), Serving::SERVING);

  auto in_flight = std::async(std::launch::async, [&] {
    grpc::ClientContext ctx;
    SetDeadline(&ctx);
    v1::PlanResponse planned;
    grpc::Status s = v1::Planner::NewStub(channel)->Plan(&ctx, ValidPlanRequest(), &planned);
    return std::make_pair(s, planned);
  });
  planner.WaitStarted();
  const absl::Time start = absl::Now();
  auto shutdown = std::async(std::launch::async, [&] { (*server)->Shutdown(absl::Seconds(5)); });

  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), Serving::NOT_SERVING);

  auto [status, planned] = in_flight.get();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(planned.status(), v1::PLAN_STATUS_OK);
  EXPECT_FALSE(planner.stopped_early());
  shutdown.get();
  EXPECT_LT(absl::Now() - start, absl::Seconds(4));  // drained, not timed out

  // New calls are refused once the server is down.
  grpc::ClientContext after;
  SetDeadline(&after, std::chrono::milliseconds(500));
  v1::PlanResponse again;
  EXPECT_FALSE(v1::Planner::NewStub(channel)->Plan(&after, ValidPlanRequest(), &again).ok());
}

// A client that gives up on a long plan (cancels its call) stops the
// planner's work too, within a few polls, instead of leaving it to run on.
TEST(ServerTest, AClientCancellingAPlanStopsThePlanner) {
  SlowPlanner planner(absl::Seconds(30));
  auto server = PredreconServer::Start(LoopbackOptions(), {nullptr, &planner});
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  grpc::ClientContext ctx;
  SetDeadline(&ctx, std::chrono::seconds(60));
  auto in_flight = std::async(std::launch::async, [&] {
    v1::PlanResponse planned;
    return v1::Planner::NewStub(channel)->Plan(&ctx, ValidPlanRequest(), &planned);
  });
  planner.WaitStarted();
  const absl::Time cancelled = absl::Now();
  ctx.TryCancel();
  EXPECT_EQ(in_flight.get().error_code(), grpc::StatusCode::CANCELLED);
  ASSERT_TRUE(planner.WaitStopped(absl::Seconds(5))) << "the planner ran on after the client cancelled";
  EXPECT_LT(absl::Now() - cancelled, absl::Seconds(2));
  EXPECT_EQ(planner.stop_code(), absl::StatusCode::kCancelled);
  (*server)->Shutdown(absl::Seconds(1));
}

TEST(ServerTest, ShutdownCancelsCallsThatOutlastTheGracePeriod) {
  SlowPlanner planner(absl::Seconds(30));
  auto server = PredreconServer::Start(LoopbackOptions(), {nullptr, &planner});
  ASSERT_TRUE(server.ok());
  auto channel = Connect(**server);
  auto in_flight = std::async(std::launch::async, [&] {
    grpc::ClientContext ctx;
    SetDeadline(&ctx, std::chrono::seconds(60));
    v1::PlanResponse planned;
    return v1::Planner::NewStub(channel)->Plan(&ctx, ValidPlanRequest(), &planned);
  });
  planner.WaitStarted();
  const absl::Time start = absl::Now();
  (*server)->Shutdown(absl::Milliseconds(200));
  EXPECT_LT(absl::Now() - start, absl::Seconds(5));
  EXPECT_FALSE(in_flight.get().ok());
  EXPECT_TRUE(planner.stopped_early());
}

}  // namespace
}  // namespace predrecon
