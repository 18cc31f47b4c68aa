// The surface prediction network (Section IV-B of the paper) and the PCN
// baseline, behind one torch-free interface: build or load a network, run it
// on partial clouds, save its weights.
//
// Both architectures share the data pre-process and the scale estimation
// header: the centroid transform T_p(p, C_C) = p - C_C (Eq. 1), a small
// PointNet whose regression and offset MLPs give per-axis scales
// (x_s + dx_s, y_s + dy_s, z_s + dz_s), s_t = their maximum (Eq. 2), and
// normalisation by s_t. They differ in the completion header:
//  - kSpm: shared per-point MLP, PointPillars-style pillar max-pool into a
//    pseudo-image over the normalised x-y square, three stride-2 conv blocks,
//    a linear coarse decoder and a folding fine decoder (coarse-to-fine).
//  - kPcn: PCN's PointNet encoder (3-128-256 | 512-1024), MLP coarse decoder
//    and folding fine decoder (Yuan et al. 2018), as the baseline.
// The fine decoder is resolution-agnostic: any multiple of the coarse count.
// Output: M_P = M_C (the input) U the inverse-normalised fine prediction.
//
// Frames and units: inputs and outputs in the world frame, metres; the
// "normalised" frame is (p - C_C) / s_t. Torch stays inside the .cc files
// (pimpl); spm_service/internal/torch_network.h exposes the module to the
// training code and tests.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"

namespace predrecon::spm {

enum class Architecture { kSpm, kPcn };

// "spm" or "pcn".
std::string ArchitectureName(Architecture architecture);
// INVALID_ARGUMENT for an unknown name.
absl::StatusOr<Architecture> ParseArchitecture(const std::string& name);

struct NetworkOptions {
  Architecture architecture = Architecture::kSpm;
  // Points of the coarse prediction (a fixed linear layer's output size).
  int coarse_points = 512;
  // Scale estimation header (both architectures): per-point MLP
  // 3 -> scale_width/2 -> scale_width, global max concatenated back, then
  // -> 2 * scale_width; regression and offset MLPs with scale_width hidden.
  int scale_width = 64;
  // kSpm: per-point MLP 5 -> point_width/2 -> point_width (input: x, y, z and
  // the x-y offset from the pillar centre), pillar grid pillar_grid^2 over the
  // normalised square [-1, 1]^2 (points outside go to the border pillars),
  // conv block widths, global feature size, folding hidden width.
  int point_width = 64;
  int pillar_grid = 32;
  int conv_width1 = 64;  // 32 -> 16
  int conv_width2 = 128;  // 16 -> 8
  int conv_width3 = 64;  // 8 -> 4, then flattened
  int global_width = 256;
  int coarse_hidden = 384;
  int fold_hidden = 64;
  // kPcn: PCN's sizes (encoder 128/256/512/1024, decoder 1024, folding 512).
  int pcn_coarse_points = 1024;
  // Half side of the folding seed square, normalised units: each fine point
  // is its coarse point's folding of a 2-D seed in [-r, r]^2.
  double fold_seed_radius = 0.05;
  // Both architectures: the confidence head's hidden width, 0 for none. The
  // head reads each fine point's folding features (after the second folding
  // layer) and its normalised position, through one hidden layer, and gives
  // the logit of the point lying within confidence_distance_m of the true
  // surface (trained with a binary cross-entropy, internal/training.h).
  int confidence_hidden = 0;
  // What the confidence means: a fine point this near the true surface
  // counts as right (metres; stored with the weights, read by nothing else).
  double confidence_distance_m = 0.25;

  // OK, or INVALID_ARGUMENT naming the field: widths in [4, 4096] (even
  // where halved), pillar_grid a multiple of 8 in [8, 256], coarse counts in
  // [16, 16384], seed radius in (0, 1], confidence_hidden 0 or in [4, 4096],
  // confidence_distance_m in (0, 10].
  absl::Status Validate() const;
  // Coarse points of the configured architecture.
  int CoarsePoints() const;
};

// What one forward pass gives for one cloud.
struct CompletionResult {
  PointCloud3f fine_m;    // the inverse-normalised fine prediction, world frame
  PointCloud3f coarse_m;  // the coarse prediction, world frame
  Eigen::Vector3d centroid_m = Eigen::Vector3d::Zero();  // C_C
  Eigen::Vector3d extent_m = Eigen::Vector3d::Zero();    // (x_s + dx_s, ...), half-extents about C_C
  double scale_m = 0.0;                                  // s_t (Eq. 2)
  // One per fine point, in [0, 1]: the confidence head's probability that
  // the point lies within NetworkOptions::confidence_distance_m of the true
  // surface. Empty when the network has no head.
  std::vector<float> confidence;
};

// Free-text metadata stored with the weights (model card fields).
struct WeightsMetadata {
  std::string model_id;
  std::string model_version;
  std::string notes;  // e.g. the training command and data
};

class Network {
 public:
  // A freshly initialised network (deterministic from `seed`). Errors:
  // INVALID_ARGUMENT for bad options; INTERNAL when LibTorch fails.
  static absl::StatusOr<std::unique_ptr<Network>> Create(const NetworkOptions& options, uint64_t seed = 0);

  // Loads a weights file written by Save. Errors: NOT_FOUND when the file
  // cannot be opened; DATA_LOSS for a wrong magic, a truncated or corrupted
  // file (checksum); FAILED_PRECONDITION for an unsupported format version;
  // INVALID_ARGUMENT when `expected_architecture` is given and differs, or
  // the stored hyper-parameters are invalid.
  static absl::StatusOr<std::unique_ptr<Network>> Load(const std::string& path,
                                                       const std::string& expected_architecture = "");

  ~Network();
  Network(const Network&) = delete;
  Network& operator=(const Network&) = delete;

  // Writes magic, format version, architecture, hyper-parameters, parameter
  // count, metadata and the tensors (with a CRC-32). Errors: UNAVAILABLE when
  // the file cannot be written; INTERNAL when LibTorch fails.
  absl::Status Save(const std::string& path, const WeightsMetadata& metadata = {}) const;

  // Runs the network in evaluation mode on a batch of clouds (world frame,
  // metres), all with the same number of points (>= 1), and returns
  // `fine_points` points per cloud (a positive multiple of the coarse count).
  // Uses the calling thread's LibTorch thread setting. Thread-safe (no
  // gradients, no state). Errors: INVALID_ARGUMENT for an empty batch,
  // unequal or empty clouds, non-finite points or a bad fine count; INTERNAL
  // when LibTorch fails.
  absl::StatusOr<std::vector<CompletionResult>> Predict(const std::vector<const PointCloud3f*>& batch,
                                                        int fine_points) const;

  // Moves the weights to `device`: "cpu", "cuda" (device 0) or "cuda:N".
  // Predict then runs there; its inputs and outputs stay host-side clouds.
  // Not thread-safe against a concurrent Predict. Errors: INVALID_ARGUMENT
  // for an unknown device name; FAILED_PRECONDITION when CUDA is asked for
  // and this build or machine has none; INTERNAL when LibTorch fails.
  absl::Status MoveTo(const std::string& device);
  // Where the weights are: "cpu" or "cuda:N".
  std::string device() const;

  const NetworkOptions& options() const;
  const WeightsMetadata& metadata() const;
  // Trainable parameters: all, and those of the scale estimation header.
  uint64_t ParameterCount() const;
  uint64_t ScaleHeaderParameterCount() const;
  // Multiply-accumulates of one forward pass (analytic, per cloud) at
  // `input_points` in and `fine_points` out; FLOPs are about twice this.
  uint64_t ForwardMacs(int input_points, int fine_points) const;

  struct Impl;
  Impl& impl() { return *impl_; }
  const Impl& impl() const { return *impl_; }

 private:
  explicit Network(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Process-wide: keeps freed tensor memory in glibc's heap instead of
// returning it to the system (mallopt M_MMAP_THRESHOLD / M_TRIM_THRESHOLD).
// Without it every forward pass page-faults its multi-megabyte activations
// afresh: measured here, 40-90 ms instead of ~12 ms for the SPM at N_C = 8192
// on one thread. Call once at start-up from executables (and the inference
// engine); not thread-safe against concurrent allocation tuning.
void TuneAllocatorForTensors();

// M_P: the input cloud followed by the fine prediction (Section IV-B), with
// per-point confidences when the network has a head: 1 for the input's
// points (observed), then the fine points' (result.confidence).
PointCloud3f PredictedSurface(const PointCloud3f& input_m, const CompletionResult& result);

}  // namespace predrecon::spm
