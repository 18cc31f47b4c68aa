// Server metrics (server/metrics.h, metrics_http.h, metrics_interceptor.h):
// the text format's counters, histogram and gauge; a PredreconServer with
// --metrics_listen counts real calls by code, shows a call in flight while
// it runs, and serves the text over HTTP (404 elsewhere).
#include "server/metrics.h"

#include <regex>
#include <thread>

#include <gmock/gmock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "absl/synchronization/notification.h"
#include "planner_service/planner.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/metrics_http.h"
#include "server/server.h"
#include "tests/support/http.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

TEST(RpcMetricsTest, CountsByCodeHistogramAndInFlight) {
  RpcMetrics m;
  m.Started("/predrecon.v1.Planner/Plan");
  m.Started("/predrecon.v1.Planner/Plan");
  m.Started("/predrecon.v1.Planner/Plan");
  m.Handled("/predrecon.v1.Planner/Plan", 0, 0.004);
  m.Handled("/predrecon.v1.Planner/Plan", 3, 0.2);
  const std::string text = m.RenderPrometheusText();
  const std::string labels = "grpc_service=\"predrecon.v1.Planner\",grpc_method=\"Plan\"";
  EXPECT_THAT(text, HasSubstr("# TYPE grpc_server_handled_total counter\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_started_total{" + labels + "} 3\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_in_flight{" + labels + "} 1\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handled_total{" + labels + ",grpc_code=\"OK\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handled_total{" + labels + ",grpc_code=\"INVALID_ARGUMENT\"} 1\n"));
  // Cumulative buckets: 0.004 s is in le=0.005 and above; 0.2 s from le=0.25.
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_bucket{" + labels + ",le=\"0.0025\"} 0\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_bucket{" + labels + ",le=\"0.005\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_bucket{" + labels + ",le=\"0.1\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_bucket{" + labels + ",le=\"0.25\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_bucket{" + labels + ",le=\"+Inf\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_count{" + labels + "} 2\n"));
  EXPECT_THAT(text, HasSubstr("grpc_server_handling_seconds_sum{" + labels + "} 0.204\n"));
  // Every sample line is "name{labels} value".
  const std::regex sample("^[a-z_]+\\{[^}]*\\} [0-9.e+-]+$");
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#') continue;
    EXPECT_TRUE(std::regex_match(line, sample)) << line;
  }
}

TEST(RpcMetricsTest, StageTimesAndSpmBatchesFromResponses) {
  RpcMetrics m;
  v1::PlanResponse hit, miss;
  hit.mutable_timings()->set_atsp_ms(10.0);
  hit.mutable_timings()->set_total_ms(80.0);
  miss.mutable_timings()->set_decode_ms(3.0);
  miss.mutable_timings()->set_total_ms(300.0);
  hit.mutable_timings()->set_map_cache(v1::MAP_CACHE_UPDATED);
  miss.mutable_timings()->set_map_cache(v1::MAP_CACHE_MISS);
  m.ObservePlan(hit);
  m.ObservePlan(miss);
  m.ObservePlan(hit);
  v1::PredictResponse predict;
  predict.mutable_timings()->set_batch_size(3);
  predict.mutable_timings()->set_queue_ms(1.5);
  m.ObservePredict(predict);
  const std::string text = m.RenderPrometheusText();
  EXPECT_THAT(text, HasSubstr("# TYPE predrecon_planner_stage_seconds histogram\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_stage_seconds_bucket{stage=\"total\",le=\"0.1\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_stage_seconds_bucket{stage=\"total\",le=\"0.5\"} 3\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_stage_seconds_sum{stage=\"total\"} 0.46\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_stage_seconds_count{stage=\"atsp\"} 3\n"));
  EXPECT_THAT(text, HasSubstr("# TYPE predrecon_planner_map_cache_total counter\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_map_cache_total{outcome=\"miss\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_map_cache_total{outcome=\"updated\"} 2\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_planner_map_cache_total{outcome=\"reused\"} 0\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_spm_batch_size_bucket{le=\"2\"} 0\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_spm_batch_size_bucket{le=\"3\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_spm_batch_size_count 1\n"));
  EXPECT_THAT(text, HasSubstr("predrecon_spm_queue_seconds_bucket{le=\"0.002\"} 1\n"));
  const std::regex sample("^[a-z_]+(\\{[^}]*\\})? [0-9.e+-]+$");
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#') continue;
    EXPECT_TRUE(std::regex_match(line, sample)) << line;
  }
}

using testing::HttpGet;

// Holds each Plan until released.
class GatedPlanner final : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput&, const StopCondition&) override {
    entered_.Notify();
    release_.WaitForNotification();
    return v1::PlanResponse();
  }
  absl::Notification entered_, release_;
};

TEST(ServerMetricsTest, CountsRealCallsAndServesThemOverHttp) {
  GatedPlanner planner;
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.metrics_listen = "127.0.0.1:0";
  ServerBackends backends;
  backends.planner = &planner;
  auto server = PredreconServer::Start(options, backends);
  ASSERT_TRUE(server.ok()) << server.status();
  const int port = (*server)->metrics_port();
  ASSERT_GT(port, 0);
  auto channel = grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials());
  auto planner_stub = v1::Planner::NewStub(channel);
  auto spm_stub = v1::SurfacePrediction::NewStub(channel);

  // A Plan held in the planner: in flight.
  std::thread call([&] {
    grpc::ClientContext context;
    v1::PlanResponse response;
    EXPECT_TRUE(planner_stub->Plan(&context, testing::ValidPlanRequest(), &response).ok());
  });
  planner.entered_.WaitForNotification();
  const std::string plan_labels = "grpc_service=\"predrecon.v1.Planner\",grpc_method=\"Plan\"";
  std::string answer = HttpGet(port, "/metrics");
  EXPECT_THAT(answer, HasSubstr("HTTP/1.1 200 OK\r\n"));
  EXPECT_THAT(answer, HasSubstr("Content-Type: text/plain; version=0.0.4"));
  EXPECT_THAT(answer, HasSubstr("grpc_server_in_flight{" + plan_labels + "} 1\n"));
  planner.release_.Notify();
  call.join();

  // A bad Plan (INVALID_ARGUMENT from validation) and a Predict with no SPM (UNIMPLEMENTED).
  {
    grpc::ClientContext context;
    v1::PlanRequest bad = testing::ValidPlanRequest();
    bad.clear_drone_id();
    v1::PlanResponse response;
    EXPECT_EQ(planner_stub->Plan(&context, bad, &response).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  }
  {
    grpc::ClientContext context;
    v1::PredictResponse response;
    EXPECT_EQ(spm_stub->Predict(&context, testing::ValidPredictRequest(), &response).error_code(),
              grpc::StatusCode::UNIMPLEMENTED);
  }
  answer = HttpGet(port, "/metrics");
  EXPECT_THAT(answer, HasSubstr("grpc_server_in_flight{" + plan_labels + "} 0\n"));
  EXPECT_THAT(answer, HasSubstr("grpc_server_started_total{" + plan_labels + "} 2\n"));
  EXPECT_THAT(answer, HasSubstr("grpc_server_handled_total{" + plan_labels + ",grpc_code=\"OK\"} 1\n"));
  EXPECT_THAT(answer, HasSubstr("grpc_server_handled_total{" + plan_labels + ",grpc_code=\"INVALID_ARGUMENT\"} 1\n"));
  EXPECT_THAT(answer, HasSubstr("grpc_server_handling_seconds_count{" + plan_labels + "} 2\n"));
  // The OK Plan's response timings (the INVALID_ARGUMENT one sent no response).
  EXPECT_THAT(answer, HasSubstr("predrecon_planner_stage_seconds_count{stage=\"total\"} 1\n"));
  EXPECT_THAT(answer, HasSubstr("grpc_service=\"predrecon.v1.SurfacePrediction\",grpc_method=\"Predict\","
                                "grpc_code=\"UNIMPLEMENTED\"} 1\n"));
  EXPECT_THAT(HttpGet(port, "/"), HasSubstr("HTTP/1.1 404"));
  EXPECT_THAT(HttpGet(port, "/"), Not(HasSubstr("grpc_server")));

  (*server)->Shutdown(absl::Seconds(1));
  EXPECT_EQ(HttpGet(port, "/metrics"), "");  // the endpoint is closed with the server
}

TEST(ServerMetricsTest, BadOrBusyMetricsAddressIsAnError) {
  EXPECT_EQ(MetricsHttpServer::Start("no-port", [] { return ""; }).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto first = MetricsHttpServer::Start("127.0.0.1:0", [] { return "x"; });
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(MetricsHttpServer::Start("127.0.0.1:" + std::to_string((*first)->port()), [] { return ""; })
                .status()
                .code(),
            absl::StatusCode::kUnavailable);
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.metrics_listen = "127.0.0.1:" + std::to_string((*first)->port());
  EXPECT_FALSE(PredreconServer::Start(options).ok());
}

}  // namespace
}  // namespace predrecon
