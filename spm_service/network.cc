// The SPM and PCN networks (network.h) on LibTorch, and their weights file.
#include "spm_service/network.h"

#include <malloc.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include <torch/torch.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "spm_service/internal/torch_network.h"

namespace predrecon::spm {

using torch::indexing::Slice;
namespace nn = torch::nn;

std::string ArchitectureName(Architecture architecture) {
  return architecture == Architecture::kPcn ? "pcn" : "spm";
}

absl::StatusOr<Architecture> ParseArchitecture(const std::string& name) {
  if (name == "spm") return Architecture::kSpm;
  if (name == "pcn") return Architecture::kPcn;
  return absl::InvalidArgumentError(absl::StrCat("unknown architecture \"", name, "\" (known: spm, pcn)"));
}

absl::Status NetworkOptions::Validate() const {
  auto width = [](const char* name, int v, bool even) -> absl::Status {
    if (v < 4 || v > 4096 || (even && v % 2 != 0)) {
      return absl::InvalidArgumentError(absl::StrCat(name, " must be in [4, 4096]", even ? " and even" : "",
                                                     ", got ", v));
    }
    return absl::OkStatus();
  };
  for (auto [name, v, even] : {std::tuple{"scale_width", scale_width, true}, {"point_width", point_width, true},
                               {"conv_width1", conv_width1, false}, {"conv_width2", conv_width2, false},
                               {"conv_width3", conv_width3, false}, {"global_width", global_width, false},
                               {"coarse_hidden", coarse_hidden, false}, {"fold_hidden", fold_hidden, false}}) {
    absl::Status s = width(name, v, even);
    if (!s.ok()) return s;
  }
  if (pillar_grid < 8 || pillar_grid > 256 || pillar_grid % 8 != 0) {
    return absl::InvalidArgumentError(absl::StrCat("pillar_grid must be a multiple of 8 in [8, 256], got ", pillar_grid));
  }
  for (auto [name, v] : {std::pair{"coarse_points", coarse_points}, {"pcn_coarse_points", pcn_coarse_points}}) {
    if (v < 16 || v > 16384) {
      return absl::InvalidArgumentError(absl::StrCat(name, " must be in [16, 16384], got ", v));
    }
  }
  if (!(fold_seed_radius > 0.0 && fold_seed_radius <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("fold_seed_radius must be in (0, 1], got ", fold_seed_radius));
  }
  if (confidence_hidden != 0) {
    absl::Status s = width("confidence_hidden", confidence_hidden, false);
    if (!s.ok()) return absl::InvalidArgumentError(absl::StrCat(s.message(), " (or 0: no confidence head)"));
  }
  if (!(confidence_distance_m > 0.0 && confidence_distance_m <= 10.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("confidence_distance_m must be in (0, 10], got ", confidence_distance_m));
  }
  return absl::OkStatus();
}

int NetworkOptions::CoarsePoints() const {
  return architecture == Architecture::kPcn ? pcn_coarse_points : coarse_points;
}

namespace internal {
namespace {

int64_t Count(const std::vector<torch::Tensor>& params) {
  int64_t n = 0;
  for (const auto& p : params) n += p.numel();
  return n;
}

// Max over points of (B, N, C) -> (B, C).
torch::Tensor MaxPool(const torch::Tensor& x) { return std::get<0>(x.max(1)); }

}  // namespace

CompletionNetImpl::CompletionNetImpl(const NetworkOptions& options)
    : options_(options), coarse_points_(options.CoarsePoints()) {
  const int sw = options.scale_width;
  s1_ = register_module("s1", nn::Linear(3, sw / 2));
  s2_ = register_module("s2", nn::Linear(sw / 2, sw));
  // [local, global] -> 2 sw, split so the global half is computed once per cloud.
  s3_local_ = register_module("s3_local", nn::Linear(sw, 2 * sw));
  s3_global_ = register_module("s3_global", nn::Linear(nn::LinearOptions(sw, 2 * sw).bias(false)));
  reg1_ = register_module("reg1", nn::Linear(2 * sw, sw));
  reg2_ = register_module("reg2", nn::Linear(sw, 3));
  off1_ = register_module("off1", nn::Linear(2 * sw, sw));
  off2_ = register_module("off2", nn::Linear(sw, 3));
  {
    torch::NoGradGuard no_grad;
    // Start near 10 m half-extents (softplus(0.54) = 1 unit) with no offset.
    reg2_->bias.fill_(0.54);
    off2_->weight.mul_(0.1);
    off2_->bias.zero_();
  }
  int global_in = 0;
  if (options.architecture == Architecture::kSpm) {
    const int pw = options.point_width;
    p1_ = register_module("p1", nn::Linear(5, pw / 2));
    p2_ = register_module("p2", nn::Linear(pw / 2, pw));
    auto conv = [](int in, int out, int stride) {
      return nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1));
    };
    c1a_ = register_module("c1a", conv(pw, options.conv_width1, 2));
    c1b_ = register_module("c1b", conv(options.conv_width1, options.conv_width1, 1));
    c2a_ = register_module("c2a", conv(options.conv_width1, options.conv_width2, 2));
    c2b_ = register_module("c2b", conv(options.conv_width2, options.conv_width2, 1));
    c3a_ = register_module("c3a", conv(options.conv_width2, options.conv_width3, 2));
    const int cells = (options.pillar_grid / 8) * (options.pillar_grid / 8);
    global_ = register_module("global_fc",  // not "global": a Python keyword breaks the archive
                               nn::Linear(options.conv_width3 * cells + pw, options.global_width));
    global_in = options.global_width;
    d1_ = register_module("d1", nn::Linear(global_in, options.coarse_hidden));
    d3_ = register_module("d3", nn::Linear(options.coarse_hidden, 3 * coarse_points_));
  } else {
    e1_ = register_module("e1", nn::Linear(3, 128));
    e2_ = register_module("e2", nn::Linear(128, 256));
    e3_local_ = register_module("e3_local", nn::Linear(256, 512));
    e3_global_ = register_module("e3_global", nn::Linear(nn::LinearOptions(256, 512).bias(false)));
    e4_ = register_module("e4", nn::Linear(512, 1024));
    global_in = 1024;
    d1_ = register_module("d1", nn::Linear(1024, 1024));
    d2_ = register_module("d2", nn::Linear(1024, 1024));
    d3_ = register_module("d3", nn::Linear(1024, 3 * coarse_points_));
  }
  const int fh = options.architecture == Architecture::kSpm ? options.fold_hidden : 512;
  fold_global_ = register_module("fold_global", nn::Linear(global_in, fh));
  fold_point_ = register_module("fold_point", nn::Linear(nn::LinearOptions(5, fh).bias(false)));
  fold2_ = register_module("fold2", nn::Linear(fh, fh));
  fold3_ = register_module("fold3", nn::Linear(fh, 3));
  if (options.confidence_hidden > 0) {
    const int pillar_in = options.architecture == Architecture::kSpm ? options.point_width : 0;
    conf1_ = register_module("conf1", nn::Linear(fh + 3 + pillar_in, options.confidence_hidden));
    conf2_ = register_module("conf2", nn::Linear(options.confidence_hidden, 1));
  }
}

torch::Tensor CompletionNetImpl::ConfidenceLogit(const ForwardOutput& out) {
  TORCH_CHECK(conf1_, "the network has no confidence head");
  std::vector<torch::Tensor> inputs = {out.fold_features, out.fine_n};
  if (out.pillar_features.defined()) {
    const torch::Tensor index = PillarIndex(out.fine_n, nullptr);  // (B, Nf)
    const int64_t width = out.pillar_features.size(2);
    inputs.push_back(out.pillar_features.gather(1, index.unsqueeze(2).expand({index.size(0), index.size(1), width})));
  }
  return conf2_(torch::relu(conf1_(torch::cat(inputs, 2)))).squeeze(2);
}

std::vector<torch::Tensor> CompletionNetImpl::ConfidenceParameters() const {
  if (!conf1_) return {};
  std::vector<torch::Tensor> params = conf1_->parameters();
  for (const torch::Tensor& p : conf2_->parameters()) params.push_back(p);
  return params;
}

torch::Tensor CompletionNetImpl::ScaleHeader(const torch::Tensor& centred_m, torch::Tensor* extent_m) {
  const torch::Tensor x = centred_m / kScaleUnitM;
  const torch::Tensor f1 = torch::relu(s2_(torch::relu(s1_(x))));       // (B, N, sw)
  const torch::Tensor g1 = MaxPool(f1);                                 // (B, sw)
  const torch::Tensor f2 = torch::relu(s3_local_(f1) + s3_global_(g1).unsqueeze(1));  // (B, N, 2 sw)
  const torch::Tensor regression = reg2_(torch::relu(reg1_(MaxPool(f2))));            // from the global feature
  const torch::Tensor offset = off2_(torch::relu(off1_(f2.mean(1))));                // local features, pooled
  *extent_m = (torch::softplus(regression) + offset) * kScaleUnitM;     // (x_s + dx_s, ...)
  return std::get<0>(extent_m->max(1));                                 // s_t, Eq. (2)
}

torch::Tensor CompletionNetImpl::PillarIndex(const torch::Tensor& points_n, torch::Tensor* centre) const {
  const int64_t grid = options_.pillar_grid;
  const torch::Tensor xy = points_n.index({Slice(), Slice(), Slice(0, 2)});
  const torch::Tensor cell = ((xy + 1.0) * (0.5 * grid)).floor().clamp(0, grid - 1);  // (B, N, 2)
  if (centre != nullptr) *centre = (cell + 0.5) * (2.0 / grid) - 1.0;
  return (cell.select(2, 1) * grid + cell.select(2, 0)).to(torch::kLong);  // (B, N)
}

torch::Tensor CompletionNetImpl::SpmGlobalFeature(const torch::Tensor& points_n, torch::Tensor* pillar_features) {
  const int64_t batch = points_n.size(0), n = points_n.size(1);
  const int64_t grid = options_.pillar_grid;
  const int64_t pw = options_.point_width;
  // Pillar of each point over [-1, 1]^2 (border pillars take the outside).
  const torch::Tensor xy = points_n.index({Slice(), Slice(), Slice(0, 2)});
  torch::Tensor centre;
  const torch::Tensor index = PillarIndex(points_n, &centre);
  // Shared per-point MLP on (x, y, z, x - x_pillar, y - y_pillar).
  const torch::Tensor features =
      torch::relu(p2_(torch::relu(p1_(torch::cat({points_n, xy - centre}, 2)))));  // (B, N, pw), >= 0
  // Max per pillar (empty pillars stay 0; features are >= 0).
  torch::Tensor pillars = torch::zeros({batch, grid * grid, pw}, features.options());
  pillars = pillars.scatter_reduce(1, index.unsqueeze(2).expand({batch, n, pw}), features, "amax",
                                   /*include_self=*/true);
  *pillar_features = pillars;
  torch::Tensor image = pillars.view({batch, grid, grid, pw}).permute({0, 3, 1, 2}).contiguous();
  image = torch::relu(c1b_(torch::relu(c1a_(image))));
  image = torch::relu(c2b_(torch::relu(c2a_(image))));
  image = torch::relu(c3a_(image));
  return torch::relu(global_(torch::cat({image.flatten(1), MaxPool(features)}, 1)));
}

torch::Tensor CompletionNetImpl::PcnGlobalFeature(const torch::Tensor& points_n) {
  const torch::Tensor f = e2_(torch::relu(e1_(points_n)));  // (B, N, 256)
  const torch::Tensor g = MaxPool(f);
  const torch::Tensor h = e4_(torch::relu(e3_local_(f) + e3_global_(g).unsqueeze(1)));  // (B, N, 1024)
  return MaxPool(h);
}

torch::Tensor CompletionNetImpl::Decode(const torch::Tensor& global, int64_t fine_points, bool random_seeds,
                                        torch::Tensor* coarse_n, torch::Tensor* fold_features) {
  const int64_t batch = global.size(0);
  torch::Tensor hidden = torch::relu(d1_(global));
  if (d2_) hidden = torch::relu(d2_(hidden));
  *coarse_n = d3_(hidden).view({batch, coarse_points_, 3});
  const int64_t up = fine_points / coarse_points_;
  const double r = options_.fold_seed_radius;
  torch::Tensor seeds;  // (B, Nc, up, 2)
  if (random_seeds) {
    seeds = (torch::rand({batch, coarse_points_, up, 2}, global.options()) * 2.0 - 1.0) * r;
  } else {
    const int64_t k = static_cast<int64_t>(std::ceil(std::sqrt(static_cast<double>(up))));
    const torch::Tensor j = torch::arange(up, global.options());
    const torch::Tensor sx = ((j.remainder(k) + 0.5) * (2.0 / k) - 1.0) * r;
    const torch::Tensor sy = ((torch::floor(j / k) + 0.5) * (2.0 / k) - 1.0) * r;
    seeds = torch::stack({sx, sy}, 1).view({1, 1, up, 2}).expand({batch, coarse_points_, up, 2});
  }
  const torch::Tensor centres = coarse_n->unsqueeze(2).expand({batch, coarse_points_, up, 3});
  torch::Tensor f = fold_point_(torch::cat({seeds, centres}, 3)) + fold_global_(global).view({batch, 1, 1, -1});
  const torch::Tensor hidden2 = torch::relu(fold2_(torch::relu(f)));
  if (fold_features != nullptr) *fold_features = hidden2.reshape({batch, fine_points, -1});
  return (centres + fold3_(hidden2)).reshape({batch, fine_points, 3});
}

ForwardOutput CompletionNetImpl::Forward(const torch::Tensor& points_m, int64_t fine_points, bool random_seeds) {
  TORCH_CHECK(points_m.dim() == 3 && points_m.size(2) == 3 && points_m.size(1) > 0, "points must be (B, N>0, 3)");
  TORCH_CHECK(fine_points > 0 && fine_points % coarse_points_ == 0, "fine_points must be a positive multiple of ",
              coarse_points_);
  ForwardOutput out;
  out.centroid_m = points_m.mean(1);                                 // C_C
  const torch::Tensor centred_m = points_m - out.centroid_m.unsqueeze(1);  // T_p, Eq. (1)
  out.scale_m = ScaleHeader(centred_m, &out.extent_m).detach().clamp_min(kMinScaleM);
  const torch::Tensor points_n = centred_m / out.scale_m.view({-1, 1, 1});
  const torch::Tensor global = options_.architecture == Architecture::kSpm
                                   ? SpmGlobalFeature(points_n, &out.pillar_features)
                                   : PcnGlobalFeature(points_n);
  out.fine_n = Decode(global, fine_points, random_seeds, &out.coarse_n, &out.fold_features);
  if (conf1_) out.confidence_logit = ConfidenceLogit(out);
  return out;
}

uint64_t CompletionNetImpl::ForwardMacs(int64_t n, int64_t fine) const {
  const int64_t sw = options_.scale_width;
  uint64_t macs = n * (3 * sw / 2 + sw / 2 * sw + sw * 2 * sw) + sw * 2 * sw  // PointNet
                  + 2 * (2 * sw * sw + sw * 3);                                  // regression, offset
  int64_t global_in = 0, fh = 0;
  if (options_.architecture == Architecture::kSpm) {
    const int64_t pw = options_.point_width, g = options_.pillar_grid;
    const int64_t c1 = options_.conv_width1, c2 = options_.conv_width2, c3 = options_.conv_width3;
    macs += n * (5 * pw / 2 + pw / 2 * pw);
    const int64_t a1 = (g / 2) * (g / 2), a2 = (g / 4) * (g / 4), a3 = (g / 8) * (g / 8);
    macs += 9 * (a1 * (pw * c1 + c1 * c1) + a2 * (c1 * c2 + c2 * c2) + a3 * c2 * c3);
    macs += (c3 * a3 + pw) * options_.global_width;
    global_in = options_.global_width;
    macs += global_in * options_.coarse_hidden + options_.coarse_hidden * 3 * coarse_points_;
    fh = options_.fold_hidden;
  } else {
    macs += n * (3 * 128 + 128 * 256 + 256 * 512 + 512 * 1024) + 256 * 512;
    global_in = 1024;
    macs += 1024 * 1024 * 2 + 1024 * 3 * coarse_points_;
    fh = 512;
  }
  macs += global_in * fh + fine * (5 * fh + fh * fh + fh * 3);
  if (options_.confidence_hidden > 0) {
    const int64_t in = fh + 3 + (options_.architecture == Architecture::kSpm ? options_.point_width : 0);
    macs += fine * (in * options_.confidence_hidden + options_.confidence_hidden);
  }
  return macs;
}

uint64_t CompletionNetImpl::ParameterCount() const { return Count(parameters()); }

uint64_t CompletionNetImpl::ScaleHeaderParameterCount() const {
  int64_t n = 0;
  for (const auto& m : {s1_, s2_, s3_local_, s3_global_, reg1_, reg2_, off1_, off2_}) n += Count(m->parameters());
  return n;
}

torch::Tensor CloudsToTensor(const std::vector<const PointCloud3f*>& clouds) {
  const int64_t n = clouds.front()->size();
  torch::Tensor t = torch::empty({static_cast<int64_t>(clouds.size()), n, 3}, torch::kFloat);
  float* dst = t.data_ptr<float>();
  for (const PointCloud3f* cloud : clouds) {
    for (const Eigen::Vector3f& p : cloud->points_m) {
      *dst++ = p.x();
      *dst++ = p.y();
      *dst++ = p.z();
    }
  }
  return t;
}

torch::Tensor TargetExtent(const torch::Tensor& target_m, const torch::Tensor& centroid_m) {
  return std::get<0>((target_m - centroid_m.unsqueeze(1)).abs().max(1));
}

}  // namespace internal

// --- Network ------------------------------------------------------------------------------------------------

struct Network::Impl {
  NetworkOptions options;
  WeightsMetadata metadata;
  internal::CompletionNet net{nullptr};
  torch::Device device{torch::kCPU};
};

namespace internal {
CompletionNet& TorchModule(Network& network) { return network.impl().net; }

absl::StatusOr<std::unique_ptr<Network>> WithConfidenceHead(const Network& base, int hidden, double distance_m,
                                                            uint64_t seed) {
  if (hidden <= 0) return absl::InvalidArgumentError(absl::StrCat("confidence_hidden must be positive, got ", hidden));
  NetworkOptions options = base.options();
  options.confidence_hidden = hidden;
  options.confidence_distance_m = distance_m;
  auto network = Network::Create(options, seed);
  if (!network.ok()) return network.status();
  torch::NoGradGuard no_grad;
  const auto from = base.impl().net->named_parameters();
  for (auto& item : (*network)->impl().net->named_parameters()) {
    if (item.key().rfind("conf", 0) == 0) continue;  // the new head
    const torch::Tensor* source = from.find(item.key());
    if (source == nullptr || source->sizes() != item.value().sizes()) {
      return absl::InternalError(absl::StrCat("parameter ", item.key(), " does not carry over"));
    }
    item.value().copy_(source->to(torch::kCPU));
  }
  (*network)->impl().metadata = base.metadata();
  return network;
}
}  // namespace internal

Network::Network(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Network::~Network() = default;

absl::StatusOr<std::unique_ptr<Network>> Network::Create(const NetworkOptions& options, uint64_t seed) {
  absl::Status valid = options.Validate();
  if (!valid.ok()) return valid;
  try {
    torch::manual_seed(seed);
    auto impl = std::make_unique<Impl>();
    impl->options = options;
    impl->net = internal::CompletionNet(options);
    impl->net->eval();
    return std::unique_ptr<Network>(new Network(std::move(impl)));
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("building the network failed: ", e.what_without_backtrace()));
  }
}

absl::Status Network::MoveTo(const std::string& device) {
  torch::Device target(torch::kCPU);
  if (device == "cpu") {
    target = torch::Device(torch::kCPU);
  } else if (device == "cuda" || device.rfind("cuda:", 0) == 0) {
    int index = 0;
    if (device != "cuda" && (!absl::SimpleAtoi(device.substr(5), &index) || index < 0)) {
      return absl::InvalidArgumentError(absl::StrCat("device \"", device, "\": expected cpu, cuda or cuda:N"));
    }
    if (!torch::cuda::is_available()) {
      return absl::FailedPreconditionError(
          absl::StrCat("device \"", device, "\": CUDA is not available in this build or on this machine"));
    }
    if (index >= static_cast<int>(torch::cuda::device_count())) {
      return absl::FailedPreconditionError(
          absl::StrCat("device \"", device, "\": only ", torch::cuda::device_count(), " CUDA device(s)"));
    }
    target = torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(index));
  } else {
    return absl::InvalidArgumentError(absl::StrCat("device \"", device, "\": expected cpu, cuda or cuda:N"));
  }
  try {
    impl_->net->to(target);
    impl_->device = target;
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("moving the network to ", device, " failed: ", e.what_without_backtrace()));
  }
  return absl::OkStatus();
}

std::string Network::device() const {
  return impl_->device.is_cuda() ? absl::StrCat("cuda:", std::max<int>(0, impl_->device.index())) : "cpu";
}

const NetworkOptions& Network::options() const { return impl_->options; }
const WeightsMetadata& Network::metadata() const { return impl_->metadata; }
uint64_t Network::ParameterCount() const { return impl_->net->ParameterCount(); }
uint64_t Network::ScaleHeaderParameterCount() const { return impl_->net->ScaleHeaderParameterCount(); }
uint64_t Network::ForwardMacs(int input_points, int fine_points) const {
  return impl_->net->ForwardMacs(input_points, fine_points);
}

absl::StatusOr<std::vector<CompletionResult>> Network::Predict(const std::vector<const PointCloud3f*>& batch,
                                                               int fine_points) const {
  if (batch.empty()) return absl::InvalidArgumentError("empty batch");
  const int coarse = impl_->options.CoarsePoints();
  if (fine_points <= 0 || fine_points % coarse != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("fine_points must be a positive multiple of ", coarse, ", got ", fine_points));
  }
  const std::size_t n = batch.front() ? batch.front()->size() : 0;
  for (std::size_t b = 0; b < batch.size(); ++b) {
    if (batch[b] == nullptr || batch[b]->empty()) return absl::InvalidArgumentError(absl::StrCat("cloud ", b, " is empty"));
    if (batch[b]->size() != n) {
      return absl::InvalidArgumentError(absl::StrCat("cloud ", b, " has ", batch[b]->size(), " points, cloud 0 has ", n));
    }
    for (const Eigen::Vector3f& p : batch[b]->points_m) {
      if (!p.allFinite()) return absl::InvalidArgumentError(absl::StrCat("cloud ", b, " has a non-finite point"));
    }
  }
  try {
    torch::NoGradGuard no_grad;
    torch::Tensor input = internal::CloudsToTensor(batch);
    if (!impl_->device.is_cpu()) input = input.to(impl_->device);
    const internal::ForwardOutput out = impl_->net->Forward(input, fine_points, /*random_seeds=*/false);
    const torch::Tensor scale = out.scale_m.view({-1, 1, 1});
    const torch::Tensor centroid = out.centroid_m.unsqueeze(1);
    // Host copies (no-ops on the CPU).
    const torch::Tensor fine = (out.fine_n * scale + centroid).to(torch::kCPU).contiguous();
    const torch::Tensor coarse = (out.coarse_n * scale + centroid).to(torch::kCPU).contiguous();
    const torch::Tensor extent = out.extent_m.to(torch::kCPU).contiguous();
    const torch::Tensor c = out.centroid_m.to(torch::kCPU).contiguous();
    const torch::Tensor scales = out.scale_m.to(torch::kCPU).contiguous();
    torch::Tensor confidence;
    if (out.confidence_logit.defined()) confidence = torch::sigmoid(out.confidence_logit).to(torch::kCPU).contiguous();
    std::vector<CompletionResult> results(batch.size());
    for (std::size_t b = 0; b < batch.size(); ++b) {
      CompletionResult& r = results[b];
      auto copy = [b](const torch::Tensor& t, PointCloud3f* cloud) {
        const int64_t m = t.size(1);
        const float* src = t.data_ptr<float>() + b * m * 3;
        cloud->points_m.resize(m);
        for (int64_t i = 0; i < m; ++i) cloud->points_m[i] = Eigen::Vector3f(src[3 * i], src[3 * i + 1], src[3 * i + 2]);
      };
      copy(fine, &r.fine_m);
      copy(coarse, &r.coarse_m);
      const float* e = extent.data_ptr<float>() + 3 * b;
      const float* cc = c.data_ptr<float>() + 3 * b;
      r.extent_m = Eigen::Vector3d(e[0], e[1], e[2]);
      r.centroid_m = Eigen::Vector3d(cc[0], cc[1], cc[2]);
      r.scale_m = scales.data_ptr<float>()[b];
      if (confidence.defined()) {
        const int64_t m = confidence.size(1);
        const float* src = confidence.data_ptr<float>() + b * m;
        r.confidence.assign(src, src + m);
      }
    }
    return results;
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("network forward failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("network forward failed: ", e.what()));
  }
}

void TuneAllocatorForTensors() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

PointCloud3f PredictedSurface(const PointCloud3f& input_m, const CompletionResult& result) {
  PointCloud3f out;
  out.points_m.reserve(input_m.size() + result.fine_m.size());
  out.points_m = input_m.points_m;
  out.points_m.insert(out.points_m.end(), result.fine_m.points_m.begin(), result.fine_m.points_m.end());
  if (result.confidence.size() == result.fine_m.size() && !result.confidence.empty()) {
    out.confidence.assign(input_m.size(), 1.0f);  // observed
    out.confidence.insert(out.confidence.end(), result.confidence.begin(), result.confidence.end());
  }
  return out;
}


// --- Weights file -------------------------------------------------------------------------------------------
//
// Layout (little-endian): 8-byte magic "PRSPMWT\n"; uint32 format version;
// uint32 header length; header text (key=value lines: architecture,
// hyper-parameters, parameter count, metadata); uint64 payload length;
// uint32 CRC-32 of the payload; payload (LibTorch archive of the module).

namespace {

constexpr char kMagic[8] = {'P', 'R', 'S', 'P', 'M', 'W', 'T', '\n'};
constexpr uint32_t kFormatVersion = 1;

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\n') out += "\\n";
    else if (c == '\\') out += "\\\\";
    else out += c;
  }
  return out;
}

std::string Unescape(const std::string& s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '\\' && i + 1 < s.size()) {
      out += s[i + 1] == 'n' ? '\n' : s[i + 1];
      ++i;
    } else {
      out += s[i];
    }
  }
  return out;
}

std::vector<std::pair<std::string, int*>> IntFields(NetworkOptions* o) {
  return {{"coarse_points", &o->coarse_points}, {"scale_width", &o->scale_width}, {"point_width", &o->point_width},
          {"pillar_grid", &o->pillar_grid},     {"conv_width1", &o->conv_width1}, {"conv_width2", &o->conv_width2},
          {"conv_width3", &o->conv_width3},     {"global_width", &o->global_width},
          {"coarse_hidden", &o->coarse_hidden}, {"fold_hidden", &o->fold_hidden},
          {"pcn_coarse_points", &o->pcn_coarse_points}};
}

template <typename T>
void PutLe(std::string* out, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i) out->push_back(static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xff));
}

template <typename T>
bool GetLe(const std::string& in, std::size_t* pos, T* v) {
  if (*pos + sizeof(T) > in.size()) return false;
  uint64_t x = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) x |= static_cast<uint64_t>(static_cast<unsigned char>(in[*pos + i])) << (8 * i);
  *v = static_cast<T>(x);
  *pos += sizeof(T);
  return true;
}

uint32_t Crc32(const std::string& data) {
  uLong crc = crc32(0L, Z_NULL, 0);
  std::size_t off = 0;
  while (off < data.size()) {
    const uInt chunk = static_cast<uInt>(std::min<std::size_t>(data.size() - off, 1u << 30));
    crc = crc32(crc, reinterpret_cast<const Bytef*>(data.data() + off), chunk);
    off += chunk;
  }
  return static_cast<uint32_t>(crc);
}

}  // namespace

absl::Status Network::Save(const std::string& path, const WeightsMetadata& metadata) const {
  std::string payload;
  try {
    torch::serialize::OutputArchive archive;
    impl_->net->save(archive);
    archive.save_to([&payload](const void* data, size_t size) {
      payload.append(static_cast<const char*>(data), size);
      return size;
    });
  } catch (const c10::Error& e) {
    return absl::InternalError(absl::StrCat("serialising the weights failed: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("serialising the weights failed: ", e.what()));
  }
  NetworkOptions o = impl_->options;
  std::string header = absl::StrCat("architecture=", ArchitectureName(o.architecture), "\n");
  for (auto& [key, value] : IntFields(&o)) absl::StrAppend(&header, key, "=", *value, "\n");
  absl::StrAppend(&header, "fold_seed_radius=", o.fold_seed_radius, "\n");
  // Written only with a head, so files without one stay byte-identical.
  if (o.confidence_hidden > 0) {
    absl::StrAppend(&header, "confidence_hidden=", o.confidence_hidden, "\n", "confidence_distance_m=",
                    o.confidence_distance_m, "\n");
  }
  absl::StrAppend(&header, "parameters=", ParameterCount(), "\n",
                  "model_id=", Escape(metadata.model_id), "\n", "model_version=", Escape(metadata.model_version),
                  "\n", "notes=", Escape(metadata.notes), "\n");
  std::string file(kMagic, sizeof(kMagic));
  PutLe<uint32_t>(&file, kFormatVersion);
  PutLe<uint32_t>(&file, static_cast<uint32_t>(header.size()));
  file += header;
  PutLe<uint64_t>(&file, payload.size());
  PutLe<uint32_t>(&file, Crc32(payload));
  file += payload;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return absl::UnavailableError(absl::StrCat("cannot write ", tmp));
    f.write(file.data(), static_cast<std::streamsize>(file.size()));
    if (!f) return absl::UnavailableError(absl::StrCat("writing ", tmp, " failed"));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return absl::UnavailableError(absl::StrCat("cannot rename to ", path));
  impl_->metadata = metadata;
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Network>> Network::Load(const std::string& path, const std::string& expected_architecture) {
  std::string file;
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) return absl::NotFoundError(absl::StrCat("cannot open weights file ", path));
    std::ostringstream ss;
    ss << f.rdbuf();
    file = ss.str();
  }
  const std::string where = absl::StrCat("weights file ", path, ": ");
  if (file.size() < sizeof(kMagic) || std::memcmp(file.data(), kMagic, sizeof(kMagic)) != 0) {
    return absl::DataLossError(absl::StrCat(where, "not a predrecon SPM weights file (bad magic)"));
  }
  std::size_t pos = sizeof(kMagic);
  uint32_t version = 0, header_size = 0;
  if (!GetLe(file, &pos, &version)) return absl::DataLossError(absl::StrCat(where, "truncated"));
  if (version != kFormatVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat(where, "format version ", version, " is not supported (this build reads ", kFormatVersion, ")"));
  }
  if (!GetLe(file, &pos, &header_size) || pos + header_size > file.size()) {
    return absl::DataLossError(absl::StrCat(where, "truncated header"));
  }
  std::map<std::string, std::string> kv;
  for (absl::string_view line : absl::StrSplit(absl::string_view(file).substr(pos, header_size), '\n', absl::SkipEmpty())) {
    const std::size_t eq = line.find('=');
    if (eq == absl::string_view::npos) return absl::DataLossError(absl::StrCat(where, "bad header line \"", line, "\""));
    kv[std::string(line.substr(0, eq))] = Unescape(std::string(line.substr(eq + 1)));
  }
  pos += header_size;
  auto arch = ParseArchitecture(kv["architecture"]);
  if (!arch.ok()) return absl::InvalidArgumentError(absl::StrCat(where, arch.status().message()));
  if (!expected_architecture.empty() && kv["architecture"] != expected_architecture) {
    return absl::InvalidArgumentError(absl::StrCat(where, "architecture is \"", kv["architecture"], "\", expected \"",
                                                   expected_architecture, "\""));
  }
  NetworkOptions options;
  options.architecture = *arch;
  for (auto& [key, value] : IntFields(&options)) {
    if (!absl::SimpleAtoi(kv[key], value)) return absl::DataLossError(absl::StrCat(where, "missing or bad ", key));
  }
  uint64_t parameters = 0;
  if (!absl::SimpleAtod(kv["fold_seed_radius"], &options.fold_seed_radius) ||
      !absl::SimpleAtoi(kv["parameters"], &parameters)) {
    return absl::DataLossError(absl::StrCat(where, "missing fold_seed_radius or parameters"));
  }
  // Optional (files without a confidence head do not have them).
  if (kv.count("confidence_hidden") && (!absl::SimpleAtoi(kv["confidence_hidden"], &options.confidence_hidden) ||
                                        !absl::SimpleAtod(kv["confidence_distance_m"], &options.confidence_distance_m))) {
    return absl::DataLossError(absl::StrCat(where, "bad confidence_hidden or confidence_distance_m"));
  }
  absl::Status valid = options.Validate();
  if (!valid.ok()) return absl::InvalidArgumentError(absl::StrCat(where, valid.message()));
  uint64_t payload_size = 0;
  uint32_t crc = 0;
  if (!GetLe(file, &pos, &payload_size) || !GetLe(file, &pos, &crc) || file.size() - pos != payload_size) {
    return absl::DataLossError(absl::StrCat(where, "truncated or oversized tensor payload"));
  }
  const std::string payload = file.substr(pos);
  if (Crc32(payload) != crc) return absl::DataLossError(absl::StrCat(where, "checksum mismatch (corrupted tensors)"));
  auto network = Create(options);
  if (!network.ok()) return network.status();
  if ((*network)->ParameterCount() != parameters) {
    return absl::InvalidArgumentError(absl::StrCat(where, "stores ", parameters, " parameters, the architecture has ",
                                                   (*network)->ParameterCount()));
  }
  try {
    internal::CompletionNet& net = (*network)->impl_->net;
    std::vector<std::vector<int64_t>> shapes;
    for (const auto& p : net->parameters()) shapes.push_back(p.sizes().vec());
    torch::serialize::InputArchive archive;
    archive.load_from(payload.data(), payload.size(), torch::Device(torch::kCPU));
    net->load(archive);
    const auto params = net->parameters();
    for (std::size_t i = 0; i < params.size(); ++i) {
      if (params[i].sizes().vec() != shapes[i]) return absl::DataLossError(absl::StrCat(where, "tensor shape mismatch"));
    }
    net->eval();
  } catch (const c10::Error& e) {
    return absl::DataLossError(absl::StrCat(where, "tensors do not load: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {  // the archive reader also throws std::runtime_error
    return absl::DataLossError(absl::StrCat(where, "tensors do not load: ", e.what()));
  }
  (*network)->impl_->metadata = {kv["model_id"], kv["model_version"], kv["notes"]};
  return network;
}

}  // namespace predrecon::spm
