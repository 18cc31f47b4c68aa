// SurfacePrediction over gRPC on 127.0.0.1 with the real inference engine as
// the predictor (a tiny randomly initialised network): GetModelInfo, Predict
// with its timings, concurrent callers batched, validation, deadlines.
#include <grpcpp/grpcpp.h>
#include <unistd.h>

#include <filesystem>
#include <future>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/proto_convert.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/server.h"
#include "spm_service/inference_engine.h"
#include "spm_service/network.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr int kInputPoints = 256;
constexpr int kFinePoints = 128;

class SpmServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    spm::NetworkOptions o;
    o.coarse_points = 64;
    o.scale_width = o.point_width = 16;
    o.pillar_grid = 16;
    o.conv_width1 = o.conv_width2 = o.conv_width3 = 16;
    o.global_width = o.coarse_hidden = 64;
    o.fold_hidden = 16;
    auto net = spm::Network::Create(o, 8);
    ASSERT_TRUE(net.ok()) << net.status();
    path_ = (std::filesystem::temp_directory_path() / ("spm_server_test_" + std::to_string(::getpid()))).string();
    ASSERT_TRUE((*net)->Save(path_, {"tiny-spm", "2026-01-01.1", ""}).ok());
    spm::InferenceEngineOptions e;
    e.weights_path = path_;
    e.input_points = kInputPoints;
    e.fine_points = kFinePoints;
    e.max_batch = 4;
    e.batch_window_ms = 50;
    e.warmup_passes = 1;
    auto engine = spm::CreateInferenceEngine(e);
    ASSERT_TRUE(engine.ok()) << engine.status();
    engine_ = std::move(*engine);
    ServerOptions s;
    s.listen = "127.0.0.1:0";
    s.enable_planner = false;
    auto server = PredreconServer::Start(s, {engine_.get(), nullptr});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    stub_ = v1::SurfacePrediction::NewStub(
        grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  }
  void TearDown() override {
    server_.reset();  // before the engine it borrows
    engine_.reset();
    std::filesystem::remove(path_);
  }

  grpc::Status Predict(const v1::PredictRequest& request, v1::PredictResponse* response,
                       std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + timeout);
    return stub_->Predict(&ctx, request, response);
  }

  std::string path_;
  std::unique_ptr<spm::InferenceEngine> engine_;
  std::unique_ptr<PredreconServer> server_;
  std::unique_ptr<v1::SurfacePrediction::Stub> stub_;
};

TEST_F(SpmServerTest, GetModelInfoDescribesTheEngine) {
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::ModelInfo info;
  const grpc::Status s = stub_->GetModelInfo(&ctx, v1::GetModelInfoRequest(), &info);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(info.model_id(), "tiny-spm");
  EXPECT_EQ(info.model_version(), "2026-01-01.1");
  EXPECT_THAT(info.architecture(), StartsWith("spm: "));
  EXPECT_GT(info.parameters(), 0u);
  EXPECT_EQ(info.input_points(), static_cast<uint32_t>(kInputPoints));
  EXPECT_EQ(info.output_points(), static_cast<uint32_t>(kFinePoints));
  EXPECT_FALSE(info.device().empty());
  EXPECT_EQ(info.threads(), 2u);
  EXPECT_EQ(info.max_batch_size(), 4u);
  EXPECT_DOUBLE_EQ(info.batch_window_ms(), 50.0);
}

TEST_F(SpmServerTest, PredictReturnsMpWithTimings) {
  const v1::PredictRequest request = testing::ValidPredictRequest();  // 64 points: resampled up to N_C
  v1::PredictResponse response;
  const grpc::Status s = Predict(request, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(response.request_id(), "req-1");
  EXPECT_EQ(response.input_points(), static_cast<uint32_t>(kInputPoints));
  EXPECT_EQ(response.predicted_points(), static_cast<uint32_t>(kFinePoints));
  EXPECT_EQ(PointCount(response.predicted_surface()), static_cast<std::size_t>(kInputPoints + kFinePoints));
  auto cloud = FromProto(response.predicted_surface(), "predicted_surface");
  ASSERT_TRUE(cloud.ok()) << cloud.status();
  // The first N_C points are the network input: points of the request's line cloud.
  for (int i = 0; i < kInputPoints; ++i) {
    EXPECT_FLOAT_EQ(cloud->points_m[i].y(), 1.0f);
    EXPECT_FLOAT_EQ(cloud->points_m[i].z(), 2.0f);
  }
  EXPECT_NEAR(response.centroid_m().y(), 1.0, 1e-4);
  EXPECT_GT(response.estimated_scale_m(), 0.0);
  EXPECT_EQ(response.model_id(), "tiny-spm");
  EXPECT_EQ(response.model_version(), "2026-01-01.1");
  const v1::PredictTimings& t = response.timings();
  EXPECT_EQ(t.batch_size(), 1u);
  EXPECT_GT(t.inference_ms(), 0.0);
  EXPECT_GE(t.queue_ms(), 0.0);
  EXPECT_GE(t.preprocess_ms(), 0.0);
  EXPECT_GE(t.total_ms(), t.inference_ms());
}

TEST_F(SpmServerTest, ConcurrentCallersAreBatchedEachWithItsOwnAnswer) {
  constexpr int kCallers = 4;
  std::vector<std::future<std::pair<grpc::Status, v1::PredictResponse>>> calls;
  for (int i = 0; i < kCallers; ++i) {
    calls.push_back(std::async(std::launch::async, [this, i] {
      v1::PredictRequest request = testing::ValidPredictRequest();
      request.set_request_id("req-" + std::to_string(i));
      PointCloud3f cloud;
      for (int k = 0; k < 100 + 100 * i; ++k) cloud.points_m.emplace_back(0.1f * k, 10.0f * i, 2.0f);
      *request.mutable_partial_surface() = ToProto(cloud);
      v1::PredictResponse response;
      grpc::Status s = Predict(request, &response);
      return std::make_pair(s, response);
    }));
  }
  uint32_t largest = 0;
  for (int i = 0; i < kCallers; ++i) {
    auto [s, response] = calls[i].get();
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.request_id(), "req-" + std::to_string(i));
    EXPECT_NEAR(response.centroid_m().y(), 10.0 * i, 1e-3);  // its own cloud's centroid
    largest = std::max(largest, response.timings().batch_size());
  }
  // The first caller may run alone if it arrives well ahead; the rest meet.
  EXPECT_GT(largest, 1u);
}

TEST_F(SpmServerTest, InvalidRequestsNameTheField) {
  v1::PredictRequest request = testing::ValidPredictRequest();
  request.mutable_partial_surface()->clear_xyz_f32le();
  v1::PredictResponse response;
  grpc::Status s = Predict(request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("partial_surface.xyz_f32le:"));
  EXPECT_THAT(s.error_message(), HasSubstr("empty"));

  request = testing::ValidPredictRequest();
  request.clear_partial_surface();
  s = Predict(request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("partial_surface:"));

  request = testing::ValidPredictRequest();
  request.set_drone_id("");
  s = Predict(request, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_THAT(s.error_message(), StartsWith("drone_id:"));
}

TEST_F(SpmServerTest, ExpiredDeadlineIsDeadlineExceeded) {
  v1::PredictResponse response;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() - std::chrono::seconds(1));
  EXPECT_EQ(stub_->Predict(&ctx, testing::ValidPredictRequest(), &response).error_code(),
            grpc::StatusCode::DEADLINE_EXCEEDED);
}

}  // namespace
}  // namespace predrecon
