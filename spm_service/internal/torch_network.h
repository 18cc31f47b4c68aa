// LibTorch side of network.h, for the training code and the tests only
// (includes <torch/torch.h>: keep it out of headers other components use).
#pragma once

#include <cstdint>

#include <torch/torch.h>

#include "spm_service/network.h"

namespace predrecon::spm::internal {

// Metres per unit of the scale header's inputs and outputs (a fixed unit,
// not a normaliser: the header sees p - C_C in units of 10 m).
inline constexpr double kScaleUnitM = 10.0;
// s_t is clamped to at least this before dividing (a degenerate input).
inline constexpr double kMinScaleM = 0.25;

// One forward pass of a batch: B clouds of N points in, metres.
struct ForwardOutput {
  torch::Tensor centroid_m;  // (B, 3), C_C
  torch::Tensor extent_m;    // (B, 3), regression + offset: half-extents about C_C
  torch::Tensor scale_m;     // (B), s_t = max over axes (Eq. 2), clamped, detached
  torch::Tensor coarse_n;    // (B, Nc, 3), normalised frame (p - C_C) / s_t
  torch::Tensor fine_n;      // (B, Nf, 3), normalised frame
  // The confidence head's inputs besides fine_n: the folding features of
  // each fine point, and (kSpm) the pillar features of the pseudo-image.
  torch::Tensor fold_features;    // (B, Nf, fold hidden)
  torch::Tensor pillar_features;  // (B, grid^2, point width); kSpm only
  torch::Tensor confidence_logit; // (B, Nf); undefined without a confidence head
};

// Both architectures in one module (only the chosen one's layers are built
// and registered). The completion header sees the input normalised by s_t
// detached: the scale header learns from its Huber loss only.
class CompletionNetImpl : public torch::nn::Module {
 public:
  explicit CompletionNetImpl(const NetworkOptions& options);

  // points_m: (B, N, 3) float, world frame. fine_points: a positive multiple
  // of the coarse count. random_seeds: folding seeds drawn uniformly in the
  // seed square (training); otherwise a fixed stratified grid (inference).
  ForwardOutput Forward(const torch::Tensor& points_m, int64_t fine_points, bool random_seeds);
  // The confidence head on Forward's output: (B, Nf) logits. Its input per
  // fine point: the folding features, the normalised position and (kSpm) the
  // features of the pillar the point falls in (empty pillars: zeros), so it
  // knows what the input showed there. Precondition: the network has a head
  // (options().confidence_hidden > 0).
  torch::Tensor ConfidenceLogit(const ForwardOutput& out);
  // The confidence head's parameters (empty without one).
  std::vector<torch::Tensor> ConfidenceParameters() const;

  uint64_t ForwardMacs(int64_t input_points, int64_t fine_points) const;
  uint64_t ParameterCount() const;
  uint64_t ScaleHeaderParameterCount() const;
  const NetworkOptions& options() const { return options_; }

 private:
  torch::Tensor ScaleHeader(const torch::Tensor& centred_m, torch::Tensor* extent_m);
  torch::Tensor SpmGlobalFeature(const torch::Tensor& points_n, torch::Tensor* pillar_features);
  // Pillar index of normalised points (B, N, 3) over [-1, 1]^2 (border pillars
  // take the outside): (B, N) long; `centre` (optional) the pillar centres.
  torch::Tensor PillarIndex(const torch::Tensor& points_n, torch::Tensor* centre) const;
  torch::Tensor PcnGlobalFeature(const torch::Tensor& points_n);
  torch::Tensor Decode(const torch::Tensor& global, int64_t fine_points, bool random_seeds, torch::Tensor* coarse_n,
                       torch::Tensor* fold_features);

  NetworkOptions options_;
  int64_t coarse_points_ = 0;
  // Scale estimation header (PointNet + regression MLP + offset MLP).
  torch::nn::Linear s1_{nullptr}, s2_{nullptr}, s3_local_{nullptr}, s3_global_{nullptr};
  torch::nn::Linear reg1_{nullptr}, reg2_{nullptr}, off1_{nullptr}, off2_{nullptr};
  // SPM surface prediction header.
  torch::nn::Linear p1_{nullptr}, p2_{nullptr};
  torch::nn::Conv2d c1a_{nullptr}, c1b_{nullptr}, c2a_{nullptr}, c2b_{nullptr}, c3a_{nullptr};
  torch::nn::Linear global_{nullptr};
  // PCN encoder.
  torch::nn::Linear e1_{nullptr}, e2_{nullptr}, e3_local_{nullptr}, e3_global_{nullptr}, e4_{nullptr};
  // Decoders (both): coarse MLP, folding.
  torch::nn::Linear d1_{nullptr}, d2_{nullptr}, d3_{nullptr};
  torch::nn::Linear fold_global_{nullptr}, fold_point_{nullptr}, fold2_{nullptr}, fold3_{nullptr};
  // Confidence head (optional).
  torch::nn::Linear conf1_{nullptr}, conf2_{nullptr};
};
TORCH_MODULE(CompletionNet);

// The module inside a Network (the same parameters: training updates them).
CompletionNet& TorchModule(Network& network);

// A copy of `base` with a freshly initialised confidence head of `hidden`
// units (deterministic from `seed`) and every other parameter as in base
// (replacing a head base has). Errors: INVALID_ARGUMENT for a bad width.
absl::StatusOr<std::unique_ptr<Network>> WithConfidenceHead(const Network& base, int hidden, double distance_m,
                                                            uint64_t seed);

// (B, N, 3) float tensor of equally sized clouds. Precondition: all have
// clouds[0]->size() points.
torch::Tensor CloudsToTensor(const std::vector<const PointCloud3f*>& clouds);

// The scale the header learns: per-axis max |y - C_C| over the ground-truth
// cloud target_m (B, M, 3) about the input centroids centroid_m (B, 3).
torch::Tensor TargetExtent(const torch::Tensor& target_m, const torch::Tensor& centroid_m);

}  // namespace predrecon::spm::internal
