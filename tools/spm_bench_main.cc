// predrecon-bench-spm: parameters, analytic FLOPs and CPU forward latency of
// the SPM and PCN networks (untrained weights: the timing does not depend on
// them), or of a weights file.
//
//   predrecon-bench-spm [--arch=spm,pcn] [--input_points=8192] [--fine_points=8192] [--threads=2]
//   predrecon-bench-spm --weights=models/spm.weights
//
// Exit status: 0 on success, 1 on an error.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_split.h"
#include "core/cli.h"
#include "spm_service/network.h"

ABSL_FLAG(std::string, arch, "spm,pcn", "architectures to measure, comma-separated (spm, pcn)");
ABSL_FLAG(std::string, weights, "", "measure this weights file instead of fresh networks");
ABSL_FLAG(int, input_points, 8192, "N_C, points per input cloud");
ABSL_FLAG(int, fine_points, 8192, "points of the fine prediction");
ABSL_FLAG(bool, flush_denormal, true, "set flush-to-zero for denormal floats (as the inference engine does)");
ABSL_FLAG(int, batch, 1, "clouds per forward pass");
ABSL_FLAG(int, threads, 2, "LibTorch intra-op threads");
ABSL_FLAG(int, runs, 30, "timed forward passes (after 5 warm-up passes)");
ABSL_FLAG(std::string, profile, "", "write a LibTorch profiler trace (chrome JSON) of 5 more passes to this file");

namespace {

int Measure(const predrecon::spm::Network& net, const std::string& label) {
  const int n = absl::GetFlag(FLAGS_input_points), fine = absl::GetFlag(FLAGS_fine_points);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-6.f, 6.f);
  predrecon::PointCloud3f cloud;
  for (int i = 0; i < n; ++i) cloud.points_m.emplace_back(u(rng), u(rng), u(rng) + 6.f);
  std::vector<const predrecon::PointCloud3f*> batch(absl::GetFlag(FLAGS_batch), &cloud);
  std::vector<double> ms;
  for (int i = 0; i < 5 + absl::GetFlag(FLAGS_runs); ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = net.Predict(batch, fine);
    const double dt = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!r.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", std::string(r.status().message()).c_str());
      return 1;
    }
    if (i >= 5) ms.push_back(dt);
  }
  if (!absl::GetFlag(FLAGS_profile).empty()) {
    torch::autograd::profiler::RecordProfile guard(absl::GetFlag(FLAGS_profile));
    for (int i = 0; i < 5; ++i) (void)net.Predict(batch, fine);
  }
  std::sort(ms.begin(), ms.end());
  const double macs = static_cast<double>(net.ForwardMacs(n, fine));
  std::printf("%-4s parameters %9llu (scale header %llu)  %.3f GFLOP/cloud  N_in %d  N_fine %d  batch %d  threads %d"
              "  forward p50 %.1f ms  p90 %.1f ms  min %.1f ms\n",
              label.c_str(), static_cast<unsigned long long>(net.ParameterCount()),
              static_cast<unsigned long long>(net.ScaleHeaderParameterCount()), 2.0 * macs * 1e-9, n, fine,
              absl::GetFlag(FLAGS_batch), absl::GetFlag(FLAGS_threads), ms[ms.size() / 2], ms[ms.size() * 9 / 10],
              ms.front());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-bench-spm: SPM / PCN parameters, FLOPs and CPU latency",
                              "tools/spm_bench_main.cc");
  predrecon::spm::TuneAllocatorForTensors();
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  at::globalContext().setFlushDenormal(absl::GetFlag(FLAGS_flush_denormal));
  if (!absl::GetFlag(FLAGS_weights).empty()) {
    auto net = predrecon::spm::Network::Load(absl::GetFlag(FLAGS_weights));
    if (!net.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", net.status().ToString().c_str());
      return 1;
    }
    return Measure(**net, predrecon::spm::ArchitectureName((*net)->options().architecture));
  }
  const std::vector<std::string> names = absl::StrSplit(absl::GetFlag(FLAGS_arch), ',', absl::SkipEmpty());
  for (const std::string& name : names) {
    auto arch = predrecon::spm::ParseArchitecture(name);
    if (!arch.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", arch.status().ToString().c_str());
      return 1;
    }
    predrecon::spm::NetworkOptions options;
    options.architecture = *arch;
    auto net = predrecon::spm::Network::Create(options, 1);
    if (!net.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", net.status().ToString().c_str());
      return 1;
    }
    if (Measure(**net, name) != 0) return 1;
  }
  return 0;
}
