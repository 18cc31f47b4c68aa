// predrecon-train-spm: trains the SPM (or the PCN baseline) on shards from
// predrecon-spm-data (issue 4). Adam, seeded, a checkpoint after every epoch
// (weights + optimiser + state; --out is resumed when it holds one),
// progress lines with loss and ETA, validation after every epoch: CD-L1
// (x1e-3), CD-L2 (x1e-4), F-score@1% in the ground truth's normalised frame
// (the target spans one unit) and the scale error |s_t - s_gt| / s_gt.
// Trains at --input_points / --target_points / --fine_points (lower than
// N_C = 8192 on CPU); the network is resolution-agnostic. Uses CUDA when
// LibTorch has it.
//
//   predrecon-train-spm --data=data/spm --out=runs/spm --arch=spm --epochs=20
//
// Exit status: 0 on success, 1 on an error, 2 on bad usage.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/cli.h"
#include "spm_service/dataset.h"
#include "spm_service/internal/torch_network.h"
#include "spm_service/internal/training.h"
#include "spm_service/network.h"

ABSL_FLAG(std::string, data, "", "folder of shard_*.bin files (predrecon-spm-data --out)");
ABSL_FLAG(std::string, out, "", "run folder: checkpoint.weights, checkpoint.optim, checkpoint.state, best.weights");
ABSL_FLAG(std::string, arch, "spm", "spm or pcn");
ABSL_FLAG(int, epochs, 10, "epochs to train (in total, counting resumed ones)");
ABSL_FLAG(int, batch, 8, "clouds per step");
ABSL_FLAG(double, lr, 1e-3, "Adam learning rate");
ABSL_FLAG(double, lr_decay, 0.7, "learning rate factor every --lr_step epochs");
ABSL_FLAG(int, lr_step, 4, "epochs between learning-rate decays");
ABSL_FLAG(uint64_t, seed, 1, "seed of initialisation, shuffling, resampling and folding seeds");
ABSL_FLAG(int, input_points, 2048, "points per input cloud while training");
ABSL_FLAG(int, target_points, 2048, "points per target cloud while training");
ABSL_FLAG(int, fine_points, 2048, "fine prediction size while training (a multiple of the coarse count)");
ABSL_FLAG(int, max_train_pairs, 0, "use at most this many training pairs (0: all)");
ABSL_FLAG(int, max_val_pairs, 200, "validate on at most this many pairs (0: all)");
ABSL_FLAG(bool, l2, false, "train with Eq. 3's squared CD-L2 instead of CD-L1");
ABSL_FLAG(double, scale_weight, 1.0, "weight of the scale header's Huber loss");
ABSL_FLAG(double, unseen_weight, 0.0,
          "weight of the unseen part's term: the target points farther than 0.2 m from the input, to the fine "
          "prediction (0: off)");
ABSL_FLAG(std::string, init_weights, "",
          "start a new run from these weights instead of a fresh network (e.g. to train a confidence head on them)");
ABSL_FLAG(int, confidence_hidden, 0,
          "add a confidence head of this width to a network that has none (0: keep the network's own)");
ABSL_FLAG(double, confidence_distance_m, 0.25, "a fine point this near the true surface counts as right (metres)");
ABSL_FLAG(double, confidence_weight, 1.0, "weight of the confidence head's cross-entropy (with a head)");
ABSL_FLAG(std::string, train, "all",
          "all: every parameter; confidence: the confidence head only, on the frozen network's fixed-seed output");
ABSL_FLAG(int, threads, 2, "LibTorch threads");
ABSL_FLAG(int, log_every, 10, "steps between progress lines");
ABSL_FLAG(std::string, model_id, "", "model id stored in the weights (default: the architecture)");

namespace {

namespace spm = predrecon::spm;
namespace internal = predrecon::spm::internal;

struct Pair {
  const std::vector<Eigen::Vector3f>* input;
  const std::vector<Eigen::Vector3f>* target;
};

std::string Hms(double seconds) {
  const int s = static_cast<int>(seconds);
  return absl::StrFormat("%d:%02d:%02d", s / 3600, (s / 60) % 60, s % 60);
}

// A batch tensor of `pairs` (input (B, N, 3), target (B, M, 3)).
std::pair<torch::Tensor, torch::Tensor> MakeBatch(const std::vector<Pair>& pairs, std::size_t first, std::size_t count,
                                                  const std::vector<std::size_t>& order, std::mt19937_64& rng,
                                                  torch::Device device) {
  std::vector<torch::Tensor> in, gt;
  for (std::size_t i = first; i < first + count; ++i) {
    const Pair& p = pairs[order[i]];
    in.push_back(internal::ResamplePoints(*p.input, absl::GetFlag(FLAGS_input_points), rng));
    gt.push_back(internal::ResamplePoints(*p.target, absl::GetFlag(FLAGS_target_points), rng));
  }
  return {torch::stack(in).to(device), torch::stack(gt).to(device)};
}

struct ConfidenceMetrics {
  double bce = 0.0, auc = 0.0, right = 0.0;  // means over batches; right: share of fine points labelled 1
  int64_t batches = 0;
};

internal::Metrics Validate(internal::CompletionNet& net, const std::vector<Pair>& val, torch::Device device,
                           ConfidenceMetrics* confidence) {
  internal::Metrics sum;
  torch::NoGradGuard no_grad;
  std::mt19937_64 rng(12345);  // the same validation clouds every epoch
  std::vector<std::size_t> order(val.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const std::size_t b = absl::GetFlag(FLAGS_batch);
  for (std::size_t s = 0; s < val.size(); s += b) {
    auto [in, gt] = MakeBatch(val, s, std::min(b, val.size() - s), order, rng, device);
    const internal::ForwardOutput out = net->Forward(in, absl::GetFlag(FLAGS_fine_points), /*random_seeds=*/false);
    internal::AccumulateMetrics(out, gt, 0.01, &sum);
    if (out.confidence_logit.defined()) {
      const torch::Tensor labels = internal::ConfidenceLabels(out, gt, net->options().confidence_distance_m);
      confidence->bce += internal::ConfidenceLoss(out.confidence_logit, labels).item<double>();
      confidence->auc += internal::RocAuc(out.confidence_logit, labels);
      confidence->right += labels.mean().item<double>();
      ++confidence->batches;
    }
  }
  return sum;
}

int Run() {
  const std::string data = absl::GetFlag(FLAGS_data), out = absl::GetFlag(FLAGS_out);
  if (data.empty() || out.empty()) {
    std::fprintf(stderr, "predrecon-train-spm: --data and --out are required\n");
    return 2;
  }
  auto arch = spm::ParseArchitecture(absl::GetFlag(FLAGS_arch));
  if (!arch.ok()) {
    std::fprintf(stderr, "predrecon-train-spm: %s\n", arch.status().ToString().c_str());
    return 2;
  }
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  spm::TuneAllocatorForTensors();
  const torch::Device device = torch::cuda::is_available() ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);

  // Data: every shard in memory (quantised clouds decoded to float).
  std::vector<std::string> shard_paths;
  for (const auto& e : std::filesystem::directory_iterator(data)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("shard_", 0) == 0 && e.path().extension() == ".bin") shard_paths.push_back(e.path().string());
  }
  std::sort(shard_paths.begin(), shard_paths.end());
  std::vector<spm::BuildingRecord> records;
  for (const std::string& path : shard_paths) {
    auto shard = spm::ReadShard(path);
    if (!shard.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: %s\n", shard.status().ToString().c_str());
      return 1;
    }
    for (auto& r : *shard) records.push_back(std::move(r));
  }
  std::vector<Pair> train, val;
  for (const spm::BuildingRecord& r : records) {
    for (const spm::PartialView& v : r.views) {
      if (v.points_m.empty() || r.target_m.empty()) continue;
      if (r.split == spm::Split::kTrain) train.push_back({&v.points_m, &r.target_m});
      if (r.split == spm::Split::kVal) val.push_back({&v.points_m, &r.target_m});
    }
  }
  const int max_train = absl::GetFlag(FLAGS_max_train_pairs), max_val = absl::GetFlag(FLAGS_max_val_pairs);
  if (max_train > 0 && static_cast<int>(train.size()) > max_train) train.resize(max_train);
  if (max_val > 0 && static_cast<int>(val.size()) > max_val) val.resize(max_val);
  if (train.empty()) {
    std::fprintf(stderr, "predrecon-train-spm: no training pairs in %s\n", data.c_str());
    return 1;
  }
  std::printf("data: %zu shards, %zu buildings, %zu train pairs, %zu val pairs; device %s, %d threads\n",
              shard_paths.size(), records.size(), train.size(), val.size(), device.str().c_str(),
              absl::GetFlag(FLAGS_threads));

  // Network: resume from --out's checkpoint when there is one.
  std::filesystem::create_directories(out);
  const std::string ckpt_weights = out + "/checkpoint.weights", ckpt_optim = out + "/checkpoint.optim",
                    ckpt_state = out + "/checkpoint.state";
  int start_epoch = 0;
  double best_cd = 1e30;
  std::unique_ptr<spm::Network> network;
  const bool resume = std::filesystem::exists(ckpt_state) && std::filesystem::exists(ckpt_weights);
  if (resume) {
    auto loaded = spm::Network::Load(ckpt_weights, spm::ArchitectureName(*arch));
    if (!loaded.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: cannot resume: %s\n", loaded.status().ToString().c_str());
      return 1;
    }
    network = std::move(*loaded);
    std::ifstream state(ckpt_state);
    state >> start_epoch >> best_cd;
    std::printf("resuming %s after epoch %d (best val criterion %.5f)\n", out.c_str(), start_epoch, best_cd);
  } else if (!absl::GetFlag(FLAGS_init_weights).empty()) {
    auto loaded = spm::Network::Load(absl::GetFlag(FLAGS_init_weights), spm::ArchitectureName(*arch));
    if (!loaded.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: --init_weights: %s\n", loaded.status().ToString().c_str());
      return 1;
    }
    network = std::move(*loaded);
    std::printf("starting from %s\n", absl::GetFlag(FLAGS_init_weights).c_str());
  } else {
    spm::NetworkOptions options;
    options.architecture = *arch;
    auto created = spm::Network::Create(options, absl::GetFlag(FLAGS_seed));
    if (!created.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: %s\n", created.status().ToString().c_str());
      return 1;
    }
    network = std::move(*created);
  }
  if (!resume && absl::GetFlag(FLAGS_confidence_hidden) > 0 && network->options().confidence_hidden == 0) {
    auto headed = internal::WithConfidenceHead(*network, absl::GetFlag(FLAGS_confidence_hidden),
                                               absl::GetFlag(FLAGS_confidence_distance_m), absl::GetFlag(FLAGS_seed));
    if (!headed.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: %s\n", headed.status().ToString().c_str());
      return 1;
    }
    network = std::move(*headed);
  }
  const std::string train_what = absl::GetFlag(FLAGS_train);
  const bool confidence_only = train_what == "confidence";
  if (train_what != "all" && !confidence_only) {
    std::fprintf(stderr, "predrecon-train-spm: --train must be all or confidence, got \"%s\"\n", train_what.c_str());
    return 2;
  }
  if (confidence_only && network->options().confidence_hidden == 0) {
    std::fprintf(stderr, "predrecon-train-spm: --train=confidence needs a confidence head (--confidence_hidden)\n");
    return 2;
  }
  internal::CompletionNet& net = internal::TorchModule(*network);
  net->to(device);
  std::printf("%s: %llu parameters (scale header %llu), %.3f GFLOP per cloud at 8192 -> 8192\n",
              spm::ArchitectureName(*arch).c_str(), static_cast<unsigned long long>(network->ParameterCount()),
              static_cast<unsigned long long>(network->ScaleHeaderParameterCount()),
              2e-9 * network->ForwardMacs(8192, 8192));
  torch::optim::Adam optimizer(confidence_only ? net->ConfidenceParameters() : net->parameters(),
                               torch::optim::AdamOptions(absl::GetFlag(FLAGS_lr)));
  const bool has_head = network->options().confidence_hidden > 0;
  const double confidence_distance_m = network->options().confidence_distance_m;
  if (has_head) {
    std::printf("confidence head: %d hidden, right = within %.2f m of the truth; training %s\n",
                network->options().confidence_hidden, confidence_distance_m, confidence_only ? "it alone" : "everything");
  }
  if (resume && std::filesystem::exists(ckpt_optim)) torch::load(optimizer, ckpt_optim);

  internal::LossOptions loss_options;
  loss_options.l1 = !absl::GetFlag(FLAGS_l2);
  loss_options.scale_weight = absl::GetFlag(FLAGS_scale_weight);
  loss_options.unseen_weight = absl::GetFlag(FLAGS_unseen_weight);
  const int epochs = absl::GetFlag(FLAGS_epochs), batch = absl::GetFlag(FLAGS_batch);
  const std::size_t steps_per_epoch = (train.size() + batch - 1) / batch;
  const auto t0 = std::chrono::steady_clock::now();
  int64_t steps_done = 0;
  spm::WeightsMetadata metadata;
  metadata.model_id = absl::GetFlag(FLAGS_model_id).empty() ? spm::ArchitectureName(*arch) : absl::GetFlag(FLAGS_model_id);
  for (int epoch = start_epoch; epoch < epochs; ++epoch) {
    const double lr = absl::GetFlag(FLAGS_lr) * std::pow(absl::GetFlag(FLAGS_lr_decay), epoch / absl::GetFlag(FLAGS_lr_step));
    for (auto& group : optimizer.param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    // Everything random in an epoch derives from (seed, epoch): a resumed run repeats it exactly.
    std::mt19937_64 rng(absl::GetFlag(FLAGS_seed) * 1000003 + epoch);
    torch::manual_seed(absl::GetFlag(FLAGS_seed) * 1000003 + epoch);
    std::vector<std::size_t> order(train.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), rng);
    net->train();
    double sum_loss = 0, sum_coarse = 0, sum_fine = 0, sum_scale = 0, sum_unseen = 0, sum_confidence = 0;
    int64_t n_loss = 0;
    for (std::size_t step = 0; step < steps_per_epoch; ++step) {
      const std::size_t first = step * batch;
      auto [in, gt] = MakeBatch(train, first, std::min<std::size_t>(batch, train.size() - first), order, rng, device);
      internal::LossTerms loss;
      torch::Tensor confidence_loss;
      if (confidence_only) {
        // The frozen network's inference output (fixed folding seeds), the head on it.
        internal::ForwardOutput fwd;
        {
          torch::NoGradGuard no_grad;
          fwd = net->Forward(in, absl::GetFlag(FLAGS_fine_points), /*random_seeds=*/false);
        }
        const torch::Tensor labels = internal::ConfidenceLabels(fwd, gt, confidence_distance_m);
        confidence_loss = internal::ConfidenceLoss(net->ConfidenceLogit(fwd), labels);
        loss.total = confidence_loss;
        loss.coarse = loss.fine = loss.scale = loss.unseen = torch::zeros({});
      } else {
        const internal::ForwardOutput fwd = net->Forward(in, absl::GetFlag(FLAGS_fine_points), /*random_seeds=*/true);
        loss = internal::Loss(fwd, gt, loss_options, in);
        if (has_head) {
          confidence_loss =
              internal::ConfidenceLoss(fwd.confidence_logit, internal::ConfidenceLabels(fwd, gt, confidence_distance_m));
          loss.total = loss.total + absl::GetFlag(FLAGS_confidence_weight) * confidence_loss;
        }
      }
      optimizer.zero_grad();
      loss.total.backward();
      optimizer.step();
      if (confidence_loss.defined()) sum_confidence += confidence_loss.item<double>();
      sum_loss += loss.total.item<double>();
      sum_coarse += loss.coarse.item<double>();
      sum_fine += loss.fine.item<double>();
      sum_scale += loss.scale.item<double>();
      sum_unseen += loss.unseen.item<double>();
      ++n_loss;
      ++steps_done;
      if ((step + 1) % absl::GetFlag(FLAGS_log_every) == 0 || step + 1 == steps_per_epoch) {
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double per_step = elapsed / steps_done;
        const double left = per_step * ((epochs - epoch - 1) * steps_per_epoch + (steps_per_epoch - step - 1));
        std::printf(
            "epoch %d/%d step %zu/%zu  loss %.5f (coarse %.5f fine %.5f scale %.5f unseen %.5f confidence %.5f)  "
            "lr %.2g  %.2f s/step  ETA %s\n",
            epoch + 1, epochs, step + 1, steps_per_epoch, sum_loss / n_loss, sum_coarse / n_loss, sum_fine / n_loss,
            sum_scale / n_loss, sum_unseen / n_loss, sum_confidence / n_loss, lr, per_step, Hms(left).c_str());
        std::fflush(stdout);
        sum_loss = sum_coarse = sum_fine = sum_scale = sum_unseen = sum_confidence = 0;
        n_loss = 0;
      }
    }
    net->eval();
    ConfidenceMetrics cm;
    const internal::Metrics m = val.empty() ? internal::Metrics{} : Validate(net, val, device, &cm);
    const double n = std::max<int64_t>(m.clouds, 1);
    // The run's criterion: CD-L1, or the head's cross-entropy when only the head trains.
    const double cd = m.clouds > 0 ? m.cd_l1 / n : 0.0;
    const double criterion = confidence_only ? cm.bce / std::max<int64_t>(cm.batches, 1) : cd;
    if (cm.batches > 0) {
      std::printf("epoch %d/%d val confidence: cross-entropy %.4f  ROC AUC %.3f  right %.1f %% of fine points\n",
                  epoch + 1, epochs, cm.bce / cm.batches, cm.auc / cm.batches, 100.0 * cm.right / cm.batches);
    }
    std::printf("epoch %d/%d val (%lld pairs): CD-L1 %.3f x1e-3  CD-L2 %.3f x1e-4  F@1%% %.1f %%  scale error %.1f %%\n",
                epoch + 1, epochs, static_cast<long long>(m.clouds), cd * 1e3, m.cd_l2 / n * 1e4,
                100.0 * m.f_score / n, 100.0 * m.scale_error / n);
    // Checkpoint: weights (CPU copy through the Network), optimiser, state.
    net->to(torch::kCPU);
    metadata.notes = absl::StrCat("epoch ", epoch + 1, "; val CD-L1 ", cd * 1e3, " x1e-3; data ", data);
    if (cm.batches > 0) {
      absl::StrAppend(&metadata.notes, "; confidence head (", confidence_only ? "trained alone" : "trained with the rest",
                      ") val cross-entropy ", cm.bce / cm.batches, ", ROC AUC ", cm.auc / cm.batches);
      if (!absl::GetFlag(FLAGS_init_weights).empty()) absl::StrAppend(&metadata.notes, "; from ", absl::GetFlag(FLAGS_init_weights));
    }
    absl::Status saved = network->Save(ckpt_weights, metadata);
    if (saved.ok() && m.clouds > 0 && criterion < best_cd) {
      best_cd = criterion;
      saved = network->Save(out + "/best.weights", metadata);
    }
    net->to(device);
    if (!saved.ok()) {
      std::fprintf(stderr, "predrecon-train-spm: %s\n", saved.ToString().c_str());
      return 1;
    }
    torch::save(optimizer, ckpt_optim);
    {
      std::ofstream state(ckpt_state + ".tmp");
      state << epoch + 1 << " " << best_cd << "\n";
    }
    std::filesystem::rename(ckpt_state + ".tmp", ckpt_state);
    std::fflush(stdout);
  }
  std::printf("done: %s/checkpoint.weights (best: %s/best.weights, val %s %.5f)\n", out.c_str(), out.c_str(),
              confidence_only ? "confidence cross-entropy" : "CD-L1", best_cd);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-train-spm: trains the SPM / PCN networks", "tools/spm_train_main.cc");
  try {
    return Run();
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "predrecon-train-spm: LibTorch error: %s\n", e.what_without_backtrace());
    return 1;
  }
}
