// The SPM inference engine (issue 4): a SurfacePredictor that loads a
// network once, warms it up, and serves concurrent Predict calls with
// dynamic batching. Callers resample their clouds to N_C points (in their own
// thread), queue, and a single worker thread gathers what arrives within
// batch_window_ms (or until max_batch requests wait), runs them and hands
// each caller its own result:
// M_P = the N_C network input U the inverse-normalised fine prediction
// (Section IV-B of the paper), 2 N_C points with the defaults.
//
// Frames and units: world frame, metres (as surface_predictor.h).
// Thread-safety: Predict and Describe may be called from any number of
// threads at once. The destructor answers queued callers with UNAVAILABLE,
// lets the batch in flight finish and waits until every caller has left
// Predict; destroy the engine only after the service that calls it.
//
// Torch stays in inference_engine.cc (this header is torch-free).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "spm_service/network.h"
#include "spm_service/surface_predictor.h"

namespace predrecon::spm {

struct InferenceEngineOptions {
  // A weights file written by Network::Save (used by the factory that loads).
  std::string weights_path;
  // N_C: every cloud is resampled to exactly this many points before the
  // network sees it (deterministically, see ResampleCloud).
  int input_points = 8192;
  // Points of the fine prediction; a positive multiple of the network's
  // coarse count. M_P has input_points + fine_points points.
  int fine_points = 8192;
  // "auto" (CUDA when LibTorch sees a GPU, else the CPU), "cpu", "cuda", "cuda:N".
  std::string device = "auto";
  // LibTorch intra-op threads of the worker (fixed; the CPU's share of work).
  int threads = 2;
  // Largest number of requests in one batch.
  int max_batch = 8;
  // How a batch runs. false (the default): one forward pass per request, in
  // queue order, so that a caller's answer is bit for bit the answer it gets
  // alone, whoever else is in the batch (batched GEMMs and convolutions round
  // differently with the batch's size, and a drone's mission must not depend
  // on what other drones asked at the same moment). true: one fused forward
  // pass for the whole batch (throughput on a GPU; answers then differ in the
  // last bits with the batch's company).
  bool fused_batch = false;
  // How long the first queued request waits for others to join its batch,
  // milliseconds (0: run whatever is queued at once).
  double batch_window_ms = 2.0;
  // Forward passes at start-up (allocator, kernels, caches warm) before the
  // engine takes calls.
  int warmup_passes = 2;

  // OK, or INVALID_ARGUMENT whose message starts with the field's name:
  // input_points in [1, 1048576], fine_points in [1, 1048576], threads in
  // [1, 256], max_batch in [1, 1024], batch_window_ms in [0, 10000],
  // warmup_passes in [0, 100], device one of the names above.
  absl::Status Validate() const;
};

// What the engine has done since it started (for tests, benchmarks, logs).
struct InferenceEngineStats {
  uint64_t batches = 0;         // batches that served callers (one forward pass each when fused)
  uint64_t requests = 0;        // requests run in those batches
  uint32_t largest_batch = 0;   // most requests in one batch
  uint64_t abandoned = 0;       // callers that left (deadline, cancellation) while queued
  uint64_t late = 0;            // callers whose deadline or cancellation came while their batch ran
};

class InferenceEngine final : public SurfacePredictor {
 public:
  ~InferenceEngine() override;
  InferenceEngine(const InferenceEngine&) = delete;
  InferenceEngine& operator=(const InferenceEngine&) = delete;

  // Resamples input.partial_surface to N_C points, waits for a batch and
  // returns M_P with its timings: queue_ms (queued until its batch started),
  // preprocess_ms (validation and resampling, in the caller's thread),
  // inference_ms (its own forward pass; a fused batch's whole pass), batch_size. Errors:
  // INVALID_ARGUMENT naming partial_surface for an empty cloud or a
  // non-finite point; DEADLINE_EXCEEDED / CANCELLED from `stop` (checked
  // before queueing and while waiting: such a caller leaves the queue at
  // once and never gets a late answer); UNAVAILABLE once shutting down;
  // INTERNAL when the forward pass fails.
  absl::StatusOr<Prediction> Predict(const PredictionInput& input, const StopCondition& stop) override;
  // Model id and version from the weights' metadata, a one-line architecture
  // summary, parameters, N_C, fine points, device, threads, batching. Never fails.
  absl::StatusOr<ModelDescription> Describe() const override;

  InferenceEngineStats stats() const;
  const InferenceEngineOptions& options() const;

  struct Impl;

 private:
  friend absl::StatusOr<std::unique_ptr<InferenceEngine>> CreateInferenceEngine(std::unique_ptr<Network> network,
                                                                                 const InferenceEngineOptions& options);
  explicit InferenceEngine(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Loads options.weights_path (Network::Load), moves it to the device, warms
// it up and starts the worker. Errors: INVALID_ARGUMENT for bad options (the
// field named first) or an empty weights_path; Network::Load's NOT_FOUND,
// DATA_LOSS, FAILED_PRECONDITION, INVALID_ARGUMENT, with "SPM weights" and
// the path in the message; FAILED_PRECONDITION for a CUDA device that is not
// there; INVALID_ARGUMENT when fine_points is not a multiple of the coarse
// count; INTERNAL when the warm-up fails.
absl::StatusOr<std::unique_ptr<InferenceEngine>> CreateInferenceEngine(const InferenceEngineOptions& options);
// The same around a network already in memory (options.weights_path unused).
absl::StatusOr<std::unique_ptr<InferenceEngine>> CreateInferenceEngine(std::unique_ptr<Network> network,
                                                                       const InferenceEngineOptions& options);

// Exactly `n` points of `cloud` (n >= 1; the cloud non-empty), deterministic
// from the cloud's content (the same points in the same order give the same
// result on every machine): more than n points -> a uniform random subset
// without replacement, in the original order; fewer -> all of them followed
// by n - size random repeats (with replacement); exactly n -> the cloud.
// Normals are dropped (the network does not use them).
PointCloud3f ResampleCloud(const PointCloud3f& cloud, std::size_t n);

}  // namespace predrecon::spm
