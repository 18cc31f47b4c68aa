// The SPM inference engine (inference_engine.h): one network, one worker
// thread, dynamic batching of concurrent callers.
#include "spm_service/inference_engine.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <future>
#include <numeric>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include <torch/torch.h>

#include "absl/base/thread_annotations.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "core/status_macros.h"

namespace predrecon::spm {
namespace {

// How often a queued caller polls its StopCondition's cancellation (the
// deadline itself is waited for exactly).
constexpr absl::Duration kCancelPoll = absl::Milliseconds(5);

absl::Status Invalid(const char* field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

bool IsDeviceName(const std::string& device) {
  if (device == "auto" || device == "cpu" || device == "cuda") return true;
  int index = 0;
  return device.rfind("cuda:", 0) == 0 && absl::SimpleAtoi(device.substr(5), &index) && index >= 0;
}

// A 64-bit hash of the point coordinates' bytes (and the count), the same on
// every machine: the resampling seed.
uint64_t ContentSeed(const PointCloud3f& cloud) {
  uint64_t h = 0xcbf29ce484222325ull ^ (static_cast<uint64_t>(cloud.size()) * 0x9e3779b97f4a7c15ull);
  for (const Eigen::Vector3f& p : cloud.points_m) {
    uint32_t w[3];
    std::memcpy(w, p.data(), sizeof(w));
    for (uint32_t x : w) h = (h ^ x) * 0x100000001b3ull;
  }
  // splitmix64's finaliser spreads the low-entropy FNV state.
  h ^= h >> 30;
  h *= 0xbf58476d1ce4e5b9ull;
  h ^= h >> 27;
  h *= 0x94d049bb133111ebull;
  return h ^ (h >> 31);
}

// Points spread over a 20 x 14 x 10 m box's surface: the warm-up input.
PointCloud3f WarmupCloud(int n) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  const Eigen::Vector3f size_m(20.f, 14.f, 10.f);
  PointCloud3f cloud;
  cloud.points_m.reserve(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    p[i % 3] = (i / 3) % 2 ? 0.5f : -0.5f;
    cloud.points_m.push_back(p.cwiseProduct(size_m));
  }
  return cloud;
}

std::string ArchitectureSummary(const NetworkOptions& o) {
  if (o.architecture == Architecture::kPcn) {
    return absl::StrCat("pcn: scale header (PointNet ", o.scale_width,
                        ") + PCN encoder (128-256 | 512-1024) + MLP coarse decoder (", o.pcn_coarse_points,
                        " points) + folding fine decoder");
  }
  return absl::StrCat("spm: scale header (PointNet ", o.scale_width, ") + pillar encoder (", o.pillar_grid, "x",
                      o.pillar_grid, " pseudo-image, conv ", o.conv_width1, "/", o.conv_width2, "/", o.conv_width3,
                      ") + linear coarse decoder (", o.coarse_points, " points) + folding fine decoder");
}

double Ms(absl::Duration d) { return absl::ToDoubleMilliseconds(d); }

// One caller's request, shared by the caller and (while its batch runs) the
// worker: a caller whose deadline passes mid-batch leaves at once, and the
// worker finishes writing into a request nobody reads any more.
struct Request {
  PointCloud3f input;  // exactly N_C points
  absl::Time enqueued;
  bool taken = false;  // in a batch (guarded by the engine's mutex, as are the rest)
  bool done = false;
  absl::Status status;
  CompletionResult result;
  double queue_ms = 0.0;
  double inference_ms = 0.0;
  uint32_t batch_size = 0;
};

}  // namespace

absl::Status InferenceEngineOptions::Validate() const {
  constexpr int kMaxPoints = 1 << 20;
  if (input_points < 1 || input_points > kMaxPoints) {
    return Invalid("input_points", absl::StrCat("must be in [1, ", kMaxPoints, "], got ", input_points));
  }
  if (fine_points < 1 || fine_points > kMaxPoints) {
    return Invalid("fine_points", absl::StrCat("must be in [1, ", kMaxPoints, "], got ", fine_points));
  }
  if (!IsDeviceName(device)) {
    return Invalid("device", absl::StrCat("expected auto, cpu, cuda or cuda:N, got \"", device, "\""));
  }
  if (threads < 1 || threads > 256) return Invalid("threads", absl::StrCat("must be in [1, 256], got ", threads));
  if (max_batch < 1 || max_batch > 1024) {
    return Invalid("max_batch", absl::StrCat("must be in [1, 1024], got ", max_batch));
  }
  if (!(batch_window_ms >= 0.0 && batch_window_ms <= 10000.0)) {
    return Invalid("batch_window_ms", absl::StrCat("must be in [0, 10000], got ", batch_window_ms));
  }
  if (warmup_passes < 0 || warmup_passes > 100) {
    return Invalid("warmup_passes", absl::StrCat("must be in [0, 100], got ", warmup_passes));
  }
  return absl::OkStatus();
}

PointCloud3f ResampleCloud(const PointCloud3f& cloud, std::size_t n) {
  PointCloud3f out;
  const std::size_t size = cloud.size();
  if (size == 0 || n == 0) return out;
  if (size == n) {
    out.points_m = cloud.points_m;
    return out;
  }
  // Our own index arithmetic on mt19937_64 (std distributions differ between
  // standard libraries; this stays the same everywhere).
  std::mt19937_64 rng(ContentSeed(cloud));
  out.points_m.reserve(n);
  if (size > n) {
    std::vector<uint32_t> index(size);
    std::iota(index.begin(), index.end(), 0u);
    for (std::size_t i = 0; i < n; ++i) {  // partial Fisher-Yates
      const std::size_t j = i + static_cast<std::size_t>(rng() % (size - i));
      std::swap(index[i], index[j]);
    }
    index.resize(n);
    std::sort(index.begin(), index.end());
    for (uint32_t i : index) out.points_m.push_back(cloud.points_m[i]);
  } else {
    out.points_m = cloud.points_m;
    for (std::size_t i = size; i < n; ++i) out.points_m.push_back(cloud.points_m[rng() % size]);
  }
  return out;
}

struct InferenceEngine::Impl {
  InferenceEngineOptions options;
  std::unique_ptr<Network> network;
  ModelDescription description;

  mutable absl::Mutex mu;
  std::deque<std::shared_ptr<Request>> queue ABSL_GUARDED_BY(mu);
  bool shutting_down ABSL_GUARDED_BY(mu) = false;
  int callers ABSL_GUARDED_BY(mu) = 0;  // threads inside Predict past the queueing
  InferenceEngineStats stats ABSL_GUARDED_BY(mu);
  std::thread worker;

  // The worker: thread settings, warm-up (reported through `ready`), then
  // batches until shutdown.
  void Run(std::promise<absl::Status>* ready);
  absl::Status WarmUp();
  void RunBatch(std::vector<std::shared_ptr<Request>>& batch, absl::Time started);
};

absl::Status InferenceEngine::Impl::WarmUp() {
  const PointCloud3f cloud = WarmupCloud(options.input_points);
  for (int pass = 0; pass < options.warmup_passes; ++pass) {
    // With fused batches, the last pass (of two or more) at max_batch, so the
    // allocator holds a full batch's activations before the first real one.
    const bool full = options.fused_batch && pass + 1 == options.warmup_passes && pass > 0;
    const std::vector<const PointCloud3f*> batch(full ? options.max_batch : 1, &cloud);
    absl::StatusOr<std::vector<CompletionResult>> r = network->Predict(batch, options.fine_points);
    if (!r.ok()) return absl::InternalError(absl::StrCat("SPM warm-up pass failed: ", r.status().message()));
  }
  return absl::OkStatus();
}

void InferenceEngine::Impl::Run(std::promise<absl::Status>* ready) {
  try {
    // Both are per thread: the worker's own intra-op team and FTZ/DAZ.
    torch::set_num_threads(options.threads);
    at::globalContext().setFlushDenormal(true);
  } catch (const c10::Error& e) {
    ready->set_value(absl::InternalError(absl::StrCat("SPM thread set-up failed: ", e.what_without_backtrace())));
    return;
  }
  absl::Status warm = WarmUp();
  const bool ok = warm.ok();
  ready->set_value(std::move(warm));  // `ready` is gone after this
  if (!ok) return;

  const absl::Duration window = absl::Milliseconds(options.batch_window_ms);
  const std::size_t max_batch = static_cast<std::size_t>(options.max_batch);
  while (true) {
    std::vector<std::shared_ptr<Request>> batch;
    absl::Time started;
    {
      absl::MutexLock lock(&mu);
      auto work_or_stop = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) { return shutting_down || !queue.empty(); };
      mu.Await(absl::Condition(&work_or_stop));
      if (shutting_down) return;  // the destructor has answered the queued callers
      // The batch closes when full or when its oldest request has waited the
      // window (at once if a backlog built up while the last batch ran); a
      // queue emptied by callers that gave up sends the worker back to wait.
      const absl::Time window_end = queue.front()->enqueued + window;
      auto full_or_gone = [this, max_batch]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
        return shutting_down || queue.empty() || queue.size() >= max_batch;
      };
      mu.AwaitWithDeadline(absl::Condition(&full_or_gone), window_end);
      if (shutting_down) return;
      if (queue.empty()) continue;
      const std::size_t n = std::min(queue.size(), max_batch);
      for (std::size_t i = 0; i < n; ++i) {
        queue.front()->taken = true;
        batch.push_back(std::move(queue.front()));
        queue.pop_front();
      }
      started = absl::Now();
    }
    RunBatch(batch, started);
  }
}

void InferenceEngine::Impl::RunBatch(std::vector<std::shared_ptr<Request>>& batch, absl::Time started) {
  {
    absl::MutexLock lock(&mu);  // counted before the first answer, so a caller sees its own batch
    ++stats.batches;
    stats.requests += batch.size();
    stats.largest_batch = std::max<uint32_t>(stats.largest_batch, static_cast<uint32_t>(batch.size()));
  }
  // The inputs are not written once queued: reading them unlocked is safe;
  // the results are written under the lock, where the callers read them.
  auto answer = [&](std::size_t first, std::size_t count, absl::StatusOr<std::vector<CompletionResult>>& results,
                    absl::Time began, double inference_ms) {
    absl::MutexLock lock(&mu);
    for (std::size_t i = 0; i < count; ++i) {
      Request& r = *batch[first + i];
      if (results.ok()) {
        r.result = std::move((*results)[i]);
      } else {
        r.status = absl::Status(results.status().code(), absl::StrCat("SPM forward pass: ", results.status().message()));
      }
      r.queue_ms = Ms(began - r.enqueued);
      r.inference_ms = inference_ms;
      r.batch_size = static_cast<uint32_t>(batch.size());
      r.done = true;
    }
  };
  if (options.fused_batch) {
    std::vector<const PointCloud3f*> clouds;
    clouds.reserve(batch.size());
    for (const auto& r : batch) clouds.push_back(&r->input);
    absl::StatusOr<std::vector<CompletionResult>> results = network->Predict(clouds, options.fine_points);
    answer(0, batch.size(), results, started, Ms(absl::Now() - started));
  } else {
    // Batch-invariant: each request's own pass, answered as soon as it is
    // done (the first caller does not wait for the last one's pass).
    for (std::size_t i = 0; i < batch.size(); ++i) {
      const absl::Time began = absl::Now();
      absl::StatusOr<std::vector<CompletionResult>> results = network->Predict({&batch[i]->input}, options.fine_points);
      answer(i, 1, results, began, Ms(absl::Now() - began));
    }
  }
}

InferenceEngine::InferenceEngine(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

InferenceEngine::~InferenceEngine() {
  Impl& e = *impl_;
  {
    absl::MutexLock lock(&e.mu);
    e.shutting_down = true;
    for (const auto& r : e.queue) {
      r->status = absl::UnavailableError("SPM inference engine is shutting down");
      r->done = true;
    }
    e.queue.clear();
  }
  if (e.worker.joinable()) e.worker.join();  // finishes the batch in flight
  absl::MutexLock lock(&e.mu);
  auto no_callers = [&e]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(e.mu) { return e.callers == 0; };
  e.mu.Await(absl::Condition(&no_callers));
}

absl::StatusOr<Prediction> InferenceEngine::Predict(const PredictionInput& input, const StopCondition& stop) {
  Impl& e = *impl_;
  const absl::Time received = absl::Now();
  RETURN_IF_ERROR(stop.Check("surface prediction"));
  const PointCloud3f& cloud = input.partial_surface;
  if (cloud.empty()) return Invalid("partial_surface", "is empty");
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.points_m[i].allFinite()) return Invalid("partial_surface", absl::StrCat("point ", i, " is not finite"));
  }
  auto request = std::make_shared<Request>();
  request->input = ResampleCloud(cloud, static_cast<std::size_t>(e.options.input_points));
  const double preprocess_ms = Ms(absl::Now() - received);

  {
    absl::MutexLock lock(&e.mu);
    if (e.shutting_down) return absl::UnavailableError("SPM inference engine is shutting down");
    ++e.callers;
    request->enqueued = absl::Now();
    e.queue.push_back(request);
    while (true) {
      if (!request->done) {
        e.mu.AwaitWithDeadline(absl::Condition(&request->done),
                               std::min(stop.deadline(), absl::Now() + kCancelPoll));
      }
      // Checked after a finished batch too: never an answer past the deadline.
      absl::Status s = stop.Check("surface prediction");
      if (s.ok() && request->done) break;
      if (!s.ok()) {
        if (request->taken) {
          ++e.stats.late;  // its batch runs (or ran) without it
        } else if (!request->done) {  // (done and never taken: answered by the shutdown)
          e.queue.erase(std::find(e.queue.begin(), e.queue.end(), request));
          ++e.stats.abandoned;
        }
        --e.callers;
        return s;
      }
    }
    --e.callers;
  }
  // Done: the worker no longer touches the request.
  const Request& r = *request;
  if (!r.status.ok()) return r.status;
  Prediction p;
  p.predicted_surface = PredictedSurface(r.input, r.result);
  p.input_points = static_cast<uint32_t>(r.input.size());
  p.predicted_points = static_cast<uint32_t>(r.result.fine_m.size());
  p.extent_m = r.result.extent_m;
  p.scale_m = r.result.scale_m;
  p.centroid_m = r.result.centroid_m;
  p.queue_ms = r.queue_ms;
  p.preprocess_ms = preprocess_ms;
  p.inference_ms = r.inference_ms;
  p.batch_size = r.batch_size;
  return p;
}

absl::StatusOr<ModelDescription> InferenceEngine::Describe() const { return impl_->description; }

InferenceEngineStats InferenceEngine::stats() const {
  absl::MutexLock lock(&impl_->mu);
  return impl_->stats;
}

const InferenceEngineOptions& InferenceEngine::options() const { return impl_->options; }

absl::StatusOr<std::unique_ptr<InferenceEngine>> CreateInferenceEngine(std::unique_ptr<Network> network,
                                                                       const InferenceEngineOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  if (network == nullptr) return absl::InvalidArgumentError("network: is null");
  const int coarse = network->options().CoarsePoints();
  if (options.fine_points % coarse != 0) {
    return Invalid("fine_points", absl::StrCat("must be a multiple of the network's coarse count ", coarse, ", got ",
                                               options.fine_points));
  }
  TuneAllocatorForTensors();
  std::string device = options.device;
  if (device == "auto") {
    bool cuda = false;
    try {
      cuda = torch::cuda::is_available();
    } catch (const c10::Error&) {
    }
    device = cuda ? "cuda" : "cpu";
  }
  if (absl::Status s = network->MoveTo(device); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat("device: ", s.message()));
  }

  auto impl = std::make_unique<InferenceEngine::Impl>();
  impl->options = options;
  impl->network = std::move(network);
  const Network& net = *impl->network;
  ModelDescription& d = impl->description;
  const std::string arch = ArchitectureName(net.options().architecture);
  d.model_id = net.metadata().model_id.empty() ? arch + "-unnamed" : net.metadata().model_id;
  d.model_version = net.metadata().model_version;
  d.architecture = ArchitectureSummary(net.options());
  d.parameters = net.ParameterCount();
  d.input_points = static_cast<uint32_t>(options.input_points);
  d.output_points = static_cast<uint32_t>(options.fine_points);
  d.device = net.device();
  d.threads = static_cast<uint32_t>(options.threads);
  d.max_batch_size = static_cast<uint32_t>(options.max_batch);
  d.batch_window_ms = options.batch_window_ms;

  std::promise<absl::Status> ready;
  std::future<absl::Status> warmed = ready.get_future();
  InferenceEngine::Impl* raw = impl.get();
  raw->worker = std::thread([raw, &ready] { raw->Run(&ready); });
  absl::Status warm = warmed.get();
  if (!warm.ok()) {
    raw->worker.join();  // it has returned after reporting
    return warm;
  }
  return std::unique_ptr<InferenceEngine>(new InferenceEngine(std::move(impl)));
}

absl::StatusOr<std::unique_ptr<InferenceEngine>> CreateInferenceEngine(const InferenceEngineOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  if (options.weights_path.empty()) return Invalid("weights_path", "is empty (no SPM weights file given)");
  absl::StatusOr<std::unique_ptr<Network>> network = Network::Load(options.weights_path);
  if (!network.ok()) {
    return absl::Status(network.status().code(), absl::StrCat("SPM weights: ", network.status().message()));
  }
  return CreateInferenceEngine(std::move(*network), options);
}

}  // namespace predrecon::spm
