// Losses and metrics of SPM training and evaluation (LibTorch; for the
// training and evaluation tools and the tests only).
//
// Chamfer distance (Eq. 3 of the paper) without a dense N x M distance
// matrix in the autograd graph: nearest neighbours are found chunk by chunk
// without gradients (memory: B x chunk x M floats at a time), then the
// distances to the gathered neighbours carry the gradient (the same gradient
// as the dense form).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include <torch/torch.h>

#include "spm_service/internal/torch_network.h"

namespace predrecon::spm::internal {

// For each point of a (B, N, 3), the index of its nearest point in b
// (B, M, 3): (B, N) long. No gradient. Rows of a are processed `chunk` at a time.
torch::Tensor NearestIndices(const torch::Tensor& a, const torch::Tensor& b, int64_t chunk = 1024);

struct ChamferTerms {
  torch::Tensor a_to_b_sq;  // (B, N): squared distance of each a point to b
  torch::Tensor b_to_a_sq;  // (B, M)
};
// Differentiable with respect to both clouds.
ChamferTerms Chamfer(const torch::Tensor& a, const torch::Tensor& b, int64_t chunk = 1024);

// (mean_a sqrt + mean_b sqrt) / 2 per cloud: (B). PoinTr's CD-L1.
torch::Tensor ChamferL1(const ChamferTerms& t);
// mean_a d^2 + mean_b d^2 per cloud: (B). Eq. (3), PoinTr's CD-L2.
torch::Tensor ChamferL2(const ChamferTerms& t);

struct LossOptions {
  bool l1 = true;             // CD-L1 (else Eq. 3's squared CD-L2)
  double scale_weight = 1.0;  // weight of the Huber loss on the per-axis scale
  double huber_delta = 0.1;   // in units of kScaleUnitM
  // The unseen part weighted (0: off): plus unseen_weight x the mean CD-L1
  // term of the target points farther than unseen_distance_m from the input
  // to the fine prediction (what the input does not show must be predicted).
  double unseen_weight = 0.0;
  double unseen_distance_m = 0.2;
};

struct LossTerms {
  torch::Tensor total, coarse, fine, scale;  // scalars (batch means)
  torch::Tensor unseen;                      // scalar; zero when unseen_weight is 0
};

// L = cd(Y_coarse, Y_gt) + cd(Y_fine, Y_gt) (Eq. 4) in the network's
// normalised frame, plus the scale header's Huber loss per axis against
// TargetExtent. target_m: (B, M, 3), world frame.
// input_m: (B, N, 3), world frame; needed only with unseen_weight > 0.
LossTerms Loss(const ForwardOutput& out, const torch::Tensor& target_m, const LossOptions& options,
               const torch::Tensor& input_m = {});

struct Metrics {
  double cd_l1 = 0.0;       // x 1e-3 reported; here raw, in the ground truth's normalised frame
  double cd_l2 = 0.0;       // x 1e-4 reported
  double f_score = 0.0;     // at `threshold` in the normalised frame
  double scale_error = 0.0; // |s_t - s_gt| / s_gt
  int64_t clouds = 0;
};
// Sums over the batch into *sum (divide by clouds for means). The frame is
// (p - C_C) / (2 s_gt), s_gt = max of TargetExtent: the target spans about
// one unit, so F-score@1% uses threshold 0.01.
void AccumulateMetrics(const ForwardOutput& out, const torch::Tensor& target_m, double threshold, Metrics* sum);

// The confidence head's targets: 1 for each fine point (B, Nf) within
// distance_m of the target cloud target_m (B, M, 3, world frame), else 0.
// No gradient.
torch::Tensor ConfidenceLabels(const ForwardOutput& out, const torch::Tensor& target_m, double distance_m);
// Mean binary cross-entropy of out.confidence_logit against labels (B, Nf).
torch::Tensor ConfidenceLoss(const torch::Tensor& logit, const torch::Tensor& labels);

// How well confidences rank the points: the area under the ROC curve of
// scores (any shape) against 0/1 labels (the probability that a random
// right point scores above a random wrong one; ties count half). 0.5 when
// one class is empty.
double RocAuc(const torch::Tensor& scores, const torch::Tensor& labels);

// Exactly n points of `points` as an (n, 3) float tensor: a random subset
// without replacement when there are enough, else all of them plus random
// repeats (in random order either way).
torch::Tensor ResamplePoints(const std::vector<Eigen::Vector3f>& points, int64_t n, std::mt19937_64& rng);

}  // namespace predrecon::spm::internal
