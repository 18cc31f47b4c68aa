// Admission control in predrecon-server's hosting library over TCP on
// 127.0.0.1 (issue 14, item 2): a server overloaded with Plan calls while its
// planner is held runs what it admitted to OK, and refuses the rest at once
// with RESOURCE_EXHAUSTED, the limit in the message and the retry hint in the
// grpc-retry-pushback-ms trailer; queue depth and refusals are in its metrics.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <future>
#include <iostream>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"
#include "absl/synchronization/notification.h"
#include "planner_service/planner.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/admission_service.h"
#include "server/metrics.h"
#include "server/server.h"
#include "spm_service/surface_predictor.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;

// Plans only once released (or stopped); counts the calls that reached it.
class GatedPlanner : public planner::Planner {
 public:
  absl::StatusOr<v1::PlanResponse> Plan(const planner::PlanInput& input, const StopCondition& stop) override {
    ++started_;
    while (!open_.HasBeenNotified()) {
      if (absl::Status s = stop.Check("planning"); !s.ok()) return s;
      open_.WaitForNotificationWithTimeout(absl::Milliseconds(5));
    }
    v1::PlanResponse r;
    r.set_status(v1::PLAN_STATUS_OK);
    r.set_message(absl::StrCat("planned for ", input.drone_id));
    return r;
  }
  void Open() { open_.Notify(); }
  int started() const { return started_.load(); }

 private:
  absl::Notification open_;
  std::atomic<int> started_{0};
};

// Predicts only once released.
class GatedPredictor : public spm::SurfacePredictor {
 public:
  absl::StatusOr<spm::Prediction> Predict(const spm::PredictionInput& input, const StopCondition& stop) override {
    ++started_;
    while (!open_.HasBeenNotified()) {
      if (absl::Status s = stop.Check("prediction"); !s.ok()) return s;
      open_.WaitForNotificationWithTimeout(absl::Milliseconds(5));
    }
    spm::Prediction p;
    p.predicted_surface = input.partial_surface;
    p.input_points = input.partial_surface.size();
    p.scale_m = 14.0;
    return p;
  }
  absl::StatusOr<spm::ModelDescription> Describe() const override {
    spm::ModelDescription d;
    d.model_id = "gated";
    return d;
  }
  void Open() { open_.Notify(); }
  int started() const { return started_.load(); }

 private:
  absl::Notification open_;
  std::atomic<int> started_{0};
};

AdmissionLimits Small(int inflight, int queue, int per_drone) {
  AdmissionLimits l;
  l.max_inflight = inflight;
  l.max_queue = queue;
  l.max_per_drone = per_drone;
  l.max_queue_wait = absl::Seconds(30);
  l.retry_after = absl::Milliseconds(300);
  return l;
}

struct Outcome {
  grpc::Status status;
  absl::Duration took;
  std::string pushback;  // the grpc-retry-pushback-ms trailer, "" without one
  std::string message;   // the response's, when OK
};

Outcome CallPlan(v1::Planner::Stub& stub, const std::string& drone, absl::Duration deadline = absl::Seconds(20)) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + absl::ToChronoMilliseconds(deadline));
  v1::PlanRequest request = testing::ValidPlanRequest();
  request.set_drone_id(drone);
  v1::PlanResponse response;
  const absl::Time t0 = absl::Now();
  Outcome out;
  out.status = stub.Plan(&ctx, request, &response);
  out.took = absl::Now() - t0;
  const auto& trailers = ctx.GetServerTrailingMetadata();
  if (auto it = trailers.find(kRetryPushbackKey); it != trailers.end()) {
    out.pushback = std::string(it->second.data(), it->second.size());
  }
  out.message = response.message();
  return out;
}

// Polls the server's metrics text until it has `line` (at most 5 s).
bool MetricsEventuallyHave(const PredreconServer& server, const std::string& line) {
  const absl::Time end = absl::Now() + absl::Seconds(5);
  do {
    if (server.metrics().RenderPrometheusText().find(line) != std::string::npos) return true;
    absl::SleepFor(absl::Milliseconds(2));
  } while (absl::Now() < end);
  return false;
}

TEST(AdmissionServerTest, OverloadedPlanAdmitsWhatFitsAndRefusesTheRestFast) {
  GatedPlanner planner;
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.enable_spm = false;
  options.plan_admission = Small(1, 1, 1);
  auto server = PredreconServer::Start(options, ServerBackends{nullptr, &planner});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));

  // One running (held in the planner), one queued behind it.
  auto running = std::async(std::launch::async, [&] { return CallPlan(*stub, "drone-a"); });
  const absl::Time until = absl::Now() + absl::Seconds(10);
  while (planner.started() < 1 && absl::Now() < until) absl::SleepFor(absl::Milliseconds(1));
  ASSERT_EQ(planner.started(), 1);
  auto queued = std::async(std::launch::async, [&] { return CallPlan(*stub, "drone-b"); });
  ASSERT_TRUE(MetricsEventuallyHave(**server, "predrecon_admission_queue_depth{service=\"predrecon.v1.Planner\"} 1"));

  // The overload: 8 drones at once. Nothing frees a slot until the planner
  // is opened below, so a call that queued instead of failing fast would
  // only end at its 5 s deadline.
  std::vector<std::future<Outcome>> burst;
  for (int i = 0; i < 8; ++i) {
    burst.push_back(std::async(std::launch::async,
                               [&, i] { return CallPlan(*stub, "drone-" + std::to_string(i + 10), absl::Seconds(5)); }));
  }
  std::vector<absl::Duration> took;
  for (auto& f : burst) {
    const Outcome o = f.get();
    ASSERT_EQ(o.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << o.status.error_message();
    EXPECT_THAT(o.status.error_message(), HasSubstr("max_queue=1"));
    EXPECT_THAT(o.status.error_message(), HasSubstr("retry after 300 ms"));
    EXPECT_EQ(o.pushback, "300");
    took.push_back(o.took);
  }
  std::sort(took.begin(), took.end());
  std::cout << "refusals of the burst: fastest " << took.front() << ", median " << took[took.size() / 2]
            << ", slowest " << took.back() << std::endl;
  // Fast: a few ms on an idle machine; bounds with room for a loaded one.
  EXPECT_LT(took[took.size() / 2], absl::Milliseconds(100)) << "median refusal";
  EXPECT_LT(took.back(), absl::Milliseconds(500)) << "slowest refusal";

  // A second call from the drone already queued is refused as over its share.
  const Outcome again = CallPlan(*stub, "drone-b", absl::Seconds(5));
  ASSERT_EQ(again.status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_THAT(again.status.error_message(), HasSubstr("drone \"drone-b\""));
  EXPECT_EQ(again.pushback, "300");
  EXPECT_LT(again.took, absl::Milliseconds(500));
  EXPECT_EQ(planner.started(), 1);  // no refused call reached the planner

  planner.Open();
  const Outcome a = running.get();
  const Outcome b = queued.get();
  EXPECT_TRUE(a.status.ok()) << a.status.error_message();
  EXPECT_TRUE(b.status.ok()) << b.status.error_message();
  EXPECT_EQ(a.message, "planned for drone-a");
  EXPECT_EQ(b.message, "planned for drone-b");
  EXPECT_EQ(a.pushback, "");
  EXPECT_EQ(planner.started(), 2);

  // And the server is usable again once the load is gone.
  const Outcome later = CallPlan(*stub, "drone-10");
  EXPECT_TRUE(later.status.ok()) << later.status.error_message();

  const std::string text = (*server)->metrics().RenderPrometheusText();
  EXPECT_THAT(text, HasSubstr("predrecon_admission_rejected_total{service=\"predrecon.v1.Planner\",reason=\"queue_full\"} 8"));
  EXPECT_THAT(text, HasSubstr("predrecon_admission_rejected_total{service=\"predrecon.v1.Planner\",reason=\"drone_limit\"} 1"));
  EXPECT_THAT(text, HasSubstr("predrecon_admission_queue_depth{service=\"predrecon.v1.Planner\"} 0"));
  EXPECT_THAT(text, HasSubstr("grpc_code=\"RESOURCE_EXHAUSTED\"} 9"));
  (*server)->Shutdown(absl::Seconds(1));
}

TEST(AdmissionServerTest, PredictIsAdmissionControlledAndModelInfoIsNot) {
  GatedPredictor predictor;
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.enable_planner = false;
  options.predict_admission = Small(1, 0, 1);
  auto server = PredreconServer::Start(options, ServerBackends{&predictor, nullptr});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub =
      v1::SurfacePrediction::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  auto predict = [&](const std::string& drone) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    v1::PredictRequest request = testing::ValidPredictRequest();
    request.set_drone_id(drone);
    v1::PredictResponse response;
    return stub->Predict(&ctx, request, &response);
  };
  auto held = std::async(std::launch::async, [&] { return predict("drone-a"); });
  const absl::Time until = absl::Now() + absl::Seconds(10);
  while (predictor.started() < 1 && absl::Now() < until) absl::SleepFor(absl::Milliseconds(1));
  ASSERT_EQ(predictor.started(), 1);

  const grpc::Status refused = predict("drone-b");
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_THAT(refused.error_message(), HasSubstr("predrecon.v1.SurfacePrediction/Predict overloaded"));
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::ModelInfo info;
    EXPECT_TRUE(stub->GetModelInfo(&ctx, v1::GetModelInfoRequest(), &info).ok());
    EXPECT_EQ(info.model_id(), "gated");
  }
  predictor.Open();
  EXPECT_TRUE(held.get().ok());
  EXPECT_THAT((*server)->metrics().RenderPrometheusText(),
              HasSubstr("predrecon_admission_rejected_total{service=\"predrecon.v1.SurfacePrediction\",reason="
                        "\"queue_full\"} 1"));
  (*server)->Shutdown(absl::Seconds(1));
}

TEST(AdmissionServerTest, OffByDefaultInTheLibrary) {
  GatedPlanner planner;
  planner.Open();
  ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.enable_spm = false;
  auto server = PredreconServer::Start(options, ServerBackends{nullptr, &planner});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::Planner::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  EXPECT_TRUE(CallPlan(*stub, "drone-a").status.ok());
  EXPECT_THAT((*server)->metrics().RenderPrometheusText(), ::testing::Not(HasSubstr("predrecon_admission")));

  options.plan_admission.max_inflight = 1;
  options.plan_admission.max_per_drone = 0;
  auto bad = PredreconServer::Start(options, ServerBackends{nullptr, &planner});
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("plan_admission.max_per_drone"));
}

}  // namespace
}  // namespace predrecon
