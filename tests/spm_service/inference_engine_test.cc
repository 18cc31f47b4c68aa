// Tests of the SPM inference engine (spm_service/inference_engine.h): loading,
// resampling to N_C, dynamic batching against single-cloud reference passes
// of the plain Network, deadlines and cancellation while queued, shutdown.
// A tiny randomly initialised network keeps the suite fast on two cores.
#include "spm_service/inference_engine.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <future>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/synchronization/barrier.h"
#include "absl/time/clock.h"

namespace predrecon::spm {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr int kInputPoints = 256;
constexpr int kFinePoints = 128;

NetworkOptions TinyOptions(Architecture arch = Architecture::kSpm) {
  NetworkOptions o;
  o.architecture = arch;
  o.coarse_points = 64;
  o.pcn_coarse_points = 64;
  o.scale_width = 16;
  o.point_width = 16;
  o.pillar_grid = 16;
  o.conv_width1 = 16;
  o.conv_width2 = 16;
  o.conv_width3 = 16;
  o.global_width = 64;
  o.coarse_hidden = 64;
  o.fold_hidden = 16;
  return o;
}

// Points on the surface of an axis-aligned box of size_m centred on centre_m.
PointCloud3f Box(const Eigen::Vector3f& size_m, const Eigen::Vector3f& centre_m, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  PointCloud3f cloud;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    p[rng() % 3] = (rng() % 2) ? 0.5f : -0.5f;
    cloud.points_m.push_back(p.cwiseProduct(size_m) + centre_m);
  }
  return cloud;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("inference_engine_test_" + std::to_string(::getpid()) + name))
      .string();
}

class InferenceEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = TempPath(::testing::UnitTest::GetInstance()->current_test_info()->name());
    auto net = Network::Create(TinyOptions(), 5);
    ASSERT_TRUE(net.ok()) << net.status();
    ASSERT_TRUE((*net)->Save(path_, {"tiny-spm", "3", "random init"}).ok());
    auto reference = Network::Load(path_);
    ASSERT_TRUE(reference.ok()) << reference.status();
    reference_ = std::move(*reference);
  }
  void TearDown() override { std::filesystem::remove(path_); }

  InferenceEngineOptions Options() const {
    InferenceEngineOptions o;
    o.weights_path = path_;
    o.input_points = kInputPoints;
    o.fine_points = kFinePoints;
    o.threads = 2;
    o.warmup_passes = 1;
    return o;
  }

  std::unique_ptr<InferenceEngine> MakeEngine(const InferenceEngineOptions& o) {
    auto engine = CreateInferenceEngine(o);
    EXPECT_TRUE(engine.ok()) << engine.status();
    return engine.ok() ? std::move(*engine) : nullptr;
  }

  // The plain network's single-cloud answer for what the engine should feed it.
  CompletionResult Reference(const PointCloud3f& cloud) const {
    const PointCloud3f input = ResampleCloud(cloud, kInputPoints);
    auto r = reference_->Predict({&input}, kFinePoints);
    EXPECT_TRUE(r.ok()) << r.status();
    return (*r)[0];
  }

  // M_P is the resampled input followed by the fine prediction, within
  // `tol_m` of the single-call reference (this thread's LibTorch settings are
  // not the engine worker's, and fused batched GEMMs round differently).
  void ExpectMatchesReference(const Prediction& p, const PointCloud3f& cloud, float tol_m = 1e-3f) const {
    const PointCloud3f input = ResampleCloud(cloud, kInputPoints);
    const CompletionResult ref = Reference(cloud);
    ASSERT_EQ(p.predicted_surface.size(), static_cast<std::size_t>(kInputPoints + kFinePoints));
    EXPECT_EQ(p.input_points, static_cast<uint32_t>(kInputPoints));
    EXPECT_EQ(p.predicted_points, static_cast<uint32_t>(kFinePoints));
    for (int i = 0; i < kInputPoints; ++i) ASSERT_EQ(p.predicted_surface.points_m[i], input.points_m[i]) << i;
    for (int i = 0; i < kFinePoints; ++i) {
      ASSERT_LT((p.predicted_surface.points_m[kInputPoints + i] - ref.fine_m.points_m[i]).norm(), tol_m) << i;
    }
    EXPECT_LT((p.centroid_m - ref.centroid_m).norm(), 1e-4);
    EXPECT_LT((p.extent_m - ref.extent_m).norm(), 1e-3);
    EXPECT_NEAR(p.scale_m, ref.scale_m, 1e-3);
  }

  // Six callers at once, in batches of up to eight: each gets its own cloud's
  // answer; unless `fused`, bit for bit the engine's answer to it alone.
  void RunBatching(bool fused);

  std::string path_;
  std::unique_ptr<Network> reference_;
};

TEST(InferenceEngineOptionsTest, DefaultsAreValidAndBadValuesNamed) {
  InferenceEngineOptions o;
  EXPECT_TRUE(o.Validate().ok());
  EXPECT_EQ(o.input_points, 8192);
  EXPECT_EQ(o.fine_points, 8192);
  EXPECT_EQ(o.device, "auto");
  EXPECT_EQ(o.threads, 2);
  EXPECT_EQ(o.max_batch, 8);
  EXPECT_DOUBLE_EQ(o.batch_window_ms, 2.0);
  EXPECT_EQ(o.warmup_passes, 2);
  o.max_batch = 0;
  EXPECT_THAT(std::string(o.Validate().message()), StartsWith("max_batch:"));
  o = InferenceEngineOptions();
  o.device = "tpu";
  EXPECT_THAT(std::string(o.Validate().message()), StartsWith("device:"));
  o = InferenceEngineOptions();
  o.batch_window_ms = -1;
  EXPECT_THAT(std::string(o.Validate().message()), StartsWith("batch_window_ms:"));
  o = InferenceEngineOptions();
  o.device = "cuda:1";
  EXPECT_TRUE(o.Validate().ok());  // a name; whether it exists is the factory's business
}

TEST(ResampleCloudTest, ExactCountsDeterministicFromContent) {
  const PointCloud3f many = Box({10, 6, 4}, {0, 0, 2}, 1000, 1), few = Box({10, 6, 4}, {0, 0, 2}, 40, 2);
  const PointCloud3f down = ResampleCloud(many, 256), up = ResampleCloud(few, 256);
  ASSERT_EQ(down.size(), 256u);
  ASSERT_EQ(up.size(), 256u);
  // Down: distinct original points in their original order.
  std::size_t at = 0;
  for (const Eigen::Vector3f& p : down.points_m) {
    while (at < many.size() && many.points_m[at] != p) ++at;
    ASSERT_LT(at, many.size()) << "not an ordered subset";
    ++at;
  }
  // Up: every original point, then repeats of them.
  for (std::size_t i = 0; i < few.size(); ++i) EXPECT_EQ(up.points_m[i], few.points_m[i]);
  for (std::size_t i = few.size(); i < up.size(); ++i) {
    EXPECT_NE(std::find(few.points_m.begin(), few.points_m.end(), up.points_m[i]), few.points_m.end());
  }
  // Deterministic, content-seeded: the same cloud the same subset, another cloud another.
  EXPECT_EQ(ResampleCloud(many, 256).points_m, down.points_m);
  EXPECT_EQ(ResampleCloud(few, 256).points_m, up.points_m);
  PointCloud3f moved = many;
  moved.points_m[0].x() += 1.0f;
  const PointCloud3f other = ResampleCloud(moved, 256);
  int same = 0;
  for (int i = 1; i < 256; ++i) same += other.points_m[i] == down.points_m[i];
  EXPECT_LT(same, 200);
  EXPECT_EQ(ResampleCloud(many, 1000).points_m, many.points_m);
  EXPECT_TRUE(ResampleCloud(PointCloud3f(), 10).empty());
}

TEST_F(InferenceEngineTest, DescribesTheLoadedModel) {
  InferenceEngineOptions o = Options();
  o.max_batch = 5;
  o.batch_window_ms = 3.5;
  auto engine = MakeEngine(o);
  ASSERT_TRUE(engine);
  auto d = engine->Describe();
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->model_id, "tiny-spm");
  EXPECT_EQ(d->model_version, "3");
  EXPECT_THAT(d->architecture, StartsWith("spm: "));
  EXPECT_EQ(d->parameters, reference_->ParameterCount());
  EXPECT_EQ(d->input_points, static_cast<uint32_t>(kInputPoints));
  EXPECT_EQ(d->output_points, static_cast<uint32_t>(kFinePoints));
  EXPECT_TRUE(d->device == "cpu" || d->device.rfind("cuda:", 0) == 0) << d->device;
  EXPECT_EQ(d->threads, 2u);
  EXPECT_EQ(d->max_batch_size, 5u);
  EXPECT_DOUBLE_EQ(d->batch_window_ms, 3.5);
}

TEST_F(InferenceEngineTest, FewerAndMoreThanNcPointsBothWork) {
  auto engine = MakeEngine(Options());
  ASSERT_TRUE(engine);
  for (int n : {1, 40, kInputPoints, 3000}) {
    PredictionInput input;
    input.drone_id = "drone-1";
    input.partial_surface = Box({12, 8, 6}, {3, -2, 3}, n, 10 + n);
    auto p = engine->Predict(input, StopCondition());
    ASSERT_TRUE(p.ok()) << n << ": " << p.status();
    EXPECT_EQ(p->input_points, static_cast<uint32_t>(kInputPoints)) << n;
    EXPECT_EQ(p->batch_size, 1u);
    EXPECT_GT(p->inference_ms, 0.0);
    EXPECT_GE(p->queue_ms, 0.0);
    EXPECT_GE(p->preprocess_ms, 0.0);
    ExpectMatchesReference(*p, input.partial_surface);
  }
}

void InferenceEngineTest::RunBatching(bool fused) {
  InferenceEngineOptions o = Options();
  o.max_batch = 8;
  o.batch_window_ms = 200;  // long enough for six threads to join on a loaded machine
  o.fused_batch = fused;
  auto engine = MakeEngine(o);
  ASSERT_TRUE(engine != nullptr);
  constexpr int kCallers = 6;
  std::vector<PointCloud3f> clouds;
  std::vector<PointCloud3f> alone;  // the engine's answer to each cloud, one caller at a time
  for (int i = 0; i < kCallers; ++i) {
    clouds.push_back(Box(Eigen::Vector3f(4.f + 3 * i, 12.f - i, 3.f + i), Eigen::Vector3f(5.f * i, -3.f * i, 2.f),
                         100 + 150 * i, 50 + i));  // fewer and more than N_C
    PredictionInput input;
    input.partial_surface = clouds.back();
    auto p = engine->Predict(input, StopCondition::WithTimeout(absl::Seconds(60)));
    ASSERT_TRUE(p.ok()) << p.status();
    ASSERT_EQ(p->batch_size, 1u);
    alone.push_back(p->predicted_surface);
  }
  std::vector<absl::StatusOr<Prediction>> results(kCallers, absl::UnknownError("not run"));
  absl::Barrier* start = new absl::Barrier(kCallers);  // deletes itself
  std::vector<std::thread> threads;
  for (int i = 0; i < kCallers; ++i) {
    threads.emplace_back([&, i] {
      PredictionInput input;
      input.drone_id = "drone-" + std::to_string(i);
      input.partial_surface = clouds[i];
      if (start->Block()) delete start;
      results[i] = engine->Predict(input, StopCondition::WithTimeout(absl::Seconds(60)));
    });
  }
  for (auto& t : threads) t.join();
  uint32_t largest = 0;
  for (int i = 0; i < kCallers; ++i) {
    ASSERT_TRUE(results[i].ok()) << i << ": " << results[i].status();
    largest = std::max(largest, results[i]->batch_size);
    ExpectMatchesReference(*results[i], clouds[i]);
    if (!fused) {
      EXPECT_TRUE(results[i]->predicted_surface.points_m == alone[i].points_m) << i << ": differs from its answer alone";
    }
  }
  EXPECT_GT(largest, 1u);
  const InferenceEngineStats stats = engine->stats();
  EXPECT_EQ(stats.requests, static_cast<uint64_t>(2 * kCallers));
  EXPECT_LT(stats.batches, static_cast<uint64_t>(2 * kCallers));
  EXPECT_EQ(stats.largest_batch, largest);
}

TEST_F(InferenceEngineTest, BatchingHandsEachCallerItsOwnResultBitForBit) { RunBatching(/*fused=*/false); }
TEST_F(InferenceEngineTest, FusedBatchingHandsEachCallerItsOwnResult) { RunBatching(/*fused=*/true); }

TEST_F(InferenceEngineTest, MaxBatchCapsABatch) {
  InferenceEngineOptions o = Options();
  o.max_batch = 2;
  o.batch_window_ms = 100;
  auto engine = MakeEngine(o);
  ASSERT_TRUE(engine);
  std::vector<std::future<absl::StatusOr<Prediction>>> calls;
  for (int i = 0; i < 5; ++i) {
    calls.push_back(std::async(std::launch::async, [&, i] {
      PredictionInput input;
      input.partial_surface = Box({6, 6, 6}, {0, 0, 3.f * i}, 300, i);
      return engine->Predict(input, StopCondition());
    }));
  }
  for (auto& c : calls) {
    auto p = c.get();
    ASSERT_TRUE(p.ok()) << p.status();
    EXPECT_LE(p->batch_size, 2u);
  }
  EXPECT_LE(engine->stats().largest_batch, 2u);
  EXPECT_GE(engine->stats().batches, 3u);
}

TEST_F(InferenceEngineTest, DeadlineOrCancellationWhileQueuedLeavesAtOnce) {
  InferenceEngineOptions o = Options();
  o.batch_window_ms = 1500;  // a lone request waits this long for company
  auto engine = MakeEngine(o);
  ASSERT_TRUE(engine);
  PredictionInput input;
  input.partial_surface = Box({6, 6, 6}, {0, 0, 3}, 500, 1);

  absl::Time start = absl::Now();
  auto late = engine->Predict(input, StopCondition::WithTimeout(absl::Milliseconds(80)));
  EXPECT_EQ(late.status().code(), absl::StatusCode::kDeadlineExceeded) << late.status();
  EXPECT_LT(absl::Now() - start, absl::Milliseconds(800));

  std::atomic<bool> cancel{false};
  std::thread canceller([&] {
    absl::SleepFor(absl::Milliseconds(60));
    cancel = true;
  });
  start = absl::Now();
  auto cancelled = engine->Predict(input, StopCondition(absl::InfiniteFuture(), [&] { return cancel.load(); }));
  canceller.join();
  EXPECT_EQ(cancelled.status().code(), absl::StatusCode::kCancelled) << cancelled.status();
  EXPECT_LT(absl::Now() - start, absl::Milliseconds(800));

  // Already expired: refused before queueing.
  EXPECT_EQ(engine->Predict(input, StopCondition(absl::Now() - absl::Seconds(1))).status().code(),
            absl::StatusCode::kDeadlineExceeded);

  InferenceEngineStats stats = engine->stats();
  EXPECT_EQ(stats.abandoned, 2u);
  EXPECT_EQ(stats.requests, 0u);  // neither left a request behind in a batch
  // The engine still serves (after the window).
  auto ok = engine->Predict(input, StopCondition::WithTimeout(absl::Seconds(30)));
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(ok->batch_size, 1u);
  EXPECT_EQ(engine->stats().requests, 1u);
}

TEST_F(InferenceEngineTest, ShutdownAnswersQueuedCallersUnavailable) {
  InferenceEngineOptions o = Options();
  o.batch_window_ms = 5000;
  auto engine = MakeEngine(o);
  ASSERT_TRUE(engine);
  // The caller holds the engine itself, not `engine`, which this thread
  // resets (reading the unique_ptr there raced with the reset: ThreadSanitizer).
  InferenceEngine* raw = engine.get();
  auto pending = std::async(std::launch::async, [raw] {
    PredictionInput input;
    input.partial_surface = Box({6, 6, 6}, {0, 0, 3}, 500, 1);
    return raw->Predict(input, StopCondition());
  });
  absl::SleepFor(absl::Milliseconds(150));  // queued, waiting for the window
  const absl::Time start = absl::Now();
  engine.reset();
  EXPECT_LT(absl::Now() - start, absl::Seconds(2));
  EXPECT_EQ(pending.get().status().code(), absl::StatusCode::kUnavailable);
}

TEST_F(InferenceEngineTest, InvalidInputIsRejectedNamingTheField) {
  auto engine = MakeEngine(Options());
  ASSERT_TRUE(engine);
  PredictionInput input;
  auto empty = engine->Predict(input, StopCondition());
  EXPECT_EQ(empty.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(empty.status().message()), StartsWith("partial_surface"));
  input.partial_surface = Box({6, 6, 6}, {0, 0, 3}, 50, 1);
  input.partial_surface.points_m[7].y() = std::numeric_limits<float>::infinity();
  auto bad = engine->Predict(input, StopCondition());
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("point 7"));
}

TEST_F(InferenceEngineTest, LoadErrorsAreClear) {
  const std::string good = [&] {
    std::ifstream f(path_, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }();
  const std::string bad = TempPath("corrupted");
  std::string data = good;
  data[data.size() - 50] ^= 0x33;  // a tensor byte
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << data;
  InferenceEngineOptions o = Options();
  o.weights_path = bad;
  auto corrupted = CreateInferenceEngine(o);
  EXPECT_EQ(corrupted.status().code(), absl::StatusCode::kDataLoss) << corrupted.status();
  EXPECT_THAT(std::string(corrupted.status().message()), HasSubstr("SPM weights"));
  EXPECT_THAT(std::string(corrupted.status().message()), HasSubstr(bad));
  std::filesystem::remove(bad);

  o.weights_path = TempPath("missing");
  EXPECT_EQ(CreateInferenceEngine(o).status().code(), absl::StatusCode::kNotFound);
  o.weights_path = "";
  EXPECT_THAT(std::string(CreateInferenceEngine(o).status().message()), StartsWith("weights_path:"));
  o = Options();
  o.fine_points = 100;  // not a multiple of 64
  auto fine = CreateInferenceEngine(o);
  EXPECT_EQ(fine.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(fine.status().message()), StartsWith("fine_points:"));
  o = Options();
  o.device = "cpu";
  auto cpu = MakeEngine(o);
  ASSERT_TRUE(cpu);
  EXPECT_EQ(cpu->Describe()->device, "cpu");
  o.device = "auto";
  if (MakeEngine(o)->Describe()->device == "cpu") {  // no GPU here: asking for one is an error
    o.device = "cuda";
    EXPECT_EQ(CreateInferenceEngine(o).status().code(), absl::StatusCode::kFailedPrecondition);
  }
}

TEST_F(InferenceEngineTest, ServesThePcnBaselineToo) {
  auto net = Network::Create(TinyOptions(Architecture::kPcn), 2);
  ASSERT_TRUE(net.ok());
  const uint64_t parameters = (*net)->ParameterCount();
  auto engine = CreateInferenceEngine(std::move(*net), Options());
  ASSERT_TRUE(engine.ok()) << engine.status();
  EXPECT_THAT((*engine)->Describe()->architecture, StartsWith("pcn: "));
  EXPECT_EQ((*engine)->Describe()->model_id, "pcn-unnamed");
  EXPECT_EQ((*engine)->Describe()->parameters, parameters);
  PredictionInput input;
  input.partial_surface = Box({6, 8, 5}, {1, 2, 3}, 700, 4);
  auto p = (*engine)->Predict(input, StopCondition());
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->predicted_surface.size(), static_cast<std::size_t>(kInputPoints + kFinePoints));
  for (const Eigen::Vector3f& q : p->predicted_surface.points_m) EXPECT_TRUE(q.allFinite());
}

}  // namespace
}  // namespace predrecon::spm
