// Losses and metrics of SPM training (internal/training.h).
#include "spm_service/internal/training.h"

#include <algorithm>
#include <numeric>

namespace predrecon::spm::internal {

torch::Tensor NearestIndices(const torch::Tensor& a, const torch::Tensor& b, int64_t chunk) {
  torch::NoGradGuard no_grad;
  const torch::Tensor b_sq = b.pow(2).sum(2).unsqueeze(1);  // (B, 1, M)
  const torch::Tensor bt = b.transpose(1, 2);               // (B, 3, M)
  std::vector<torch::Tensor> parts;
  for (int64_t s = 0; s < a.size(1); s += chunk) {
    const torch::Tensor ac = a.narrow(1, s, std::min(chunk, a.size(1) - s));
    const torch::Tensor d = ac.pow(2).sum(2).unsqueeze(2) + b_sq - 2.0 * torch::bmm(ac, bt);
    parts.push_back(std::get<1>(d.min(2)));
  }
  return torch::cat(parts, 1);
}

namespace {
torch::Tensor SqDistToGathered(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& index) {
  const torch::Tensor nearest = b.gather(1, index.unsqueeze(2).expand({index.size(0), index.size(1), 3}));
  return (a - nearest).pow(2).sum(2);
}
}  // namespace

ChamferTerms Chamfer(const torch::Tensor& a, const torch::Tensor& b, int64_t chunk) {
  ChamferTerms t;
  t.a_to_b_sq = SqDistToGathered(a, b, NearestIndices(a, b, chunk));
  t.b_to_a_sq = SqDistToGathered(b, a, NearestIndices(b, a, chunk));
  return t;
}

torch::Tensor ChamferL1(const ChamferTerms& t) {
  // The epsilon keeps the gradient of sqrt finite at coincident points.
  return 0.5 * ((t.a_to_b_sq + 1e-12).sqrt().mean(1) + (t.b_to_a_sq + 1e-12).sqrt().mean(1));
}

torch::Tensor ChamferL2(const ChamferTerms& t) { return t.a_to_b_sq.mean(1) + t.b_to_a_sq.mean(1); }

LossTerms Loss(const ForwardOutput& out, const torch::Tensor& target_m, const LossOptions& options,
               const torch::Tensor& input_m) {
  const torch::Tensor target_n = (target_m - out.centroid_m.unsqueeze(1)) / out.scale_m.view({-1, 1, 1});
  auto cd = [&](const ChamferTerms& t) { return (options.l1 ? ChamferL1(t) : ChamferL2(t)).mean(); };
  LossTerms l;
  l.coarse = cd(Chamfer(out.coarse_n, target_n));
  const ChamferTerms fine = Chamfer(out.fine_n, target_n);
  l.fine = cd(fine);
  l.unseen = torch::zeros({}, target_m.options());
  if (options.unseen_weight > 0 && input_m.defined()) {
    torch::Tensor unseen;
    {
      torch::NoGradGuard no_grad;
      const torch::Tensor nearest = SqDistToGathered(target_m, input_m, NearestIndices(target_m, input_m));
      unseen = (nearest > options.unseen_distance_m * options.unseen_distance_m).to(target_m.scalar_type());
    }
    const torch::Tensor d = options.l1 ? (fine.b_to_a_sq + 1e-12).sqrt() : fine.b_to_a_sq;
    l.unseen = ((d * unseen).sum(1) / unseen.sum(1).clamp_min(1.0)).mean();
  }
  const torch::Tensor extent_gt = TargetExtent(target_m, out.centroid_m).detach();
  l.scale = torch::nn::functional::huber_loss(
      out.extent_m / kScaleUnitM, extent_gt / kScaleUnitM,
      torch::nn::functional::HuberLossFuncOptions().delta(options.huber_delta));
  l.total = l.coarse + l.fine + options.scale_weight * l.scale + options.unseen_weight * l.unseen;
  return l;
}

void AccumulateMetrics(const ForwardOutput& out, const torch::Tensor& target_m, double threshold, Metrics* sum) {
  torch::NoGradGuard no_grad;
  const torch::Tensor extent_gt = TargetExtent(target_m, out.centroid_m);
  const torch::Tensor s_gt = std::get<0>(extent_gt.max(1)).clamp_min(kMinScaleM);  // (B)
  const torch::Tensor c = out.centroid_m.unsqueeze(1);
  const torch::Tensor norm = (2.0 * s_gt).view({-1, 1, 1});
  const torch::Tensor pred = out.fine_n * out.scale_m.view({-1, 1, 1}) / norm;  // (fine_m - C_C) / (2 s_gt)
  const torch::Tensor gt = (target_m - c) / norm;
  const ChamferTerms t = Chamfer(pred, gt);
  const double th_sq = threshold * threshold;
  const torch::Tensor precision = (t.a_to_b_sq < th_sq).to(torch::kFloat).mean(1);
  const torch::Tensor recall = (t.b_to_a_sq < th_sq).to(torch::kFloat).mean(1);
  const torch::Tensor f = 2.0 * precision * recall / (precision + recall).clamp_min(1e-12);
  sum->cd_l1 += ChamferL1(t).sum().item<double>();
  sum->cd_l2 += ChamferL2(t).sum().item<double>();
  sum->f_score += f.sum().item<double>();
  sum->scale_error += ((out.scale_m - s_gt).abs() / s_gt).sum().item<double>();
  sum->clouds += out.scale_m.size(0);
}

torch::Tensor ConfidenceLabels(const ForwardOutput& out, const torch::Tensor& target_m, double distance_m) {
  torch::NoGradGuard no_grad;
  const torch::Tensor fine_m = out.fine_n * out.scale_m.view({-1, 1, 1}) + out.centroid_m.unsqueeze(1);
  // Small chunks: the targets are dense (all 16 384 samples), the distance block stays ~10 MB.
  const torch::Tensor d_sq = SqDistToGathered(fine_m, target_m, NearestIndices(fine_m, target_m, 128));
  return (d_sq < distance_m * distance_m).to(torch::kFloat);
}

torch::Tensor ConfidenceLoss(const torch::Tensor& logit, const torch::Tensor& labels) {
  return torch::nn::functional::binary_cross_entropy_with_logits(logit, labels);
}

double RocAuc(const torch::Tensor& scores, const torch::Tensor& labels) {
  const torch::Tensor s = scores.detach().flatten().to(torch::kCPU, torch::kDouble).contiguous();
  const torch::Tensor l = labels.detach().flatten().to(torch::kCPU, torch::kDouble).contiguous();
  const int64_t n = s.numel();
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  const double* sv = s.data_ptr<double>();
  const double* lv = l.data_ptr<double>();
  std::sort(order.begin(), order.end(), [sv](int64_t a, int64_t b) { return sv[a] < sv[b]; });
  // Mann-Whitney U: the positives' mid-ranks.
  double positives = 0, rank_sum = 0;
  for (int64_t i = 0; i < n;) {
    int64_t j = i;
    while (j < n && sv[order[j]] == sv[order[i]]) ++j;
    const double mid_rank = 0.5 * (i + 1 + j);  // ranks i+1 .. j
    for (int64_t k = i; k < j; ++k) {
      if (lv[order[k]] > 0.5) {
        positives += 1;
        rank_sum += mid_rank;
      }
    }
    i = j;
  }
  const double negatives = n - positives;
  if (positives == 0 || negatives == 0) return 0.5;
  return (rank_sum - positives * (positives + 1) / 2) / (positives * negatives);
}

torch::Tensor ResamplePoints(const std::vector<Eigen::Vector3f>& points, int64_t n, std::mt19937_64& rng) {
  std::vector<int64_t> idx(points.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::vector<int64_t> chosen;
  chosen.reserve(n);
  if (static_cast<int64_t>(points.size()) >= n) {
    for (int64_t i = 0; i < n; ++i) {  // partial Fisher-Yates
      const int64_t j = i + static_cast<int64_t>(rng() % (points.size() - i));
      std::swap(idx[i], idx[j]);
      chosen.push_back(idx[i]);
    }
  } else {
    chosen = idx;
    while (static_cast<int64_t>(chosen.size()) < n) chosen.push_back(static_cast<int64_t>(rng() % points.size()));
    std::shuffle(chosen.begin(), chosen.end(), rng);
  }
  torch::Tensor t = torch::empty({n, 3}, torch::kFloat);
  float* dst = t.data_ptr<float>();
  for (int64_t i : chosen) {
    const Eigen::Vector3f& p = points[i];
    *dst++ = p.x();
    *dst++ = p.y();
    *dst++ = p.z();
  }
  return t;
}

}  // namespace predrecon::spm::internal
