// predrecon-bench-spm: parameters, analytic FLOPs and CPU forward latency of
// the SPM and PCN networks (untrained weights: the timing does not depend on
// them), or of a weights file; with --mode=engine, the inference engine's
// latency at batch 1 and its throughput with concurrent callers.
//
//   predrecon-bench-spm [--arch=spm,pcn] [--input_points=8192] [--fine_points=8192] [--threads=2]
//   predrecon-bench-spm --weights=models/spm.weights
//   predrecon-bench-spm --mode=engine [--arch=spm,pcn | --weights=FILE] [--calls=50] [--callers=8]
//                       [--rounds=5] [--markdown=FILE]
//
// Engine mode: --calls sequential Predict calls from one caller (each its own
// batch of 1: latency inside the engine, p50/p99, with the batch window it
// waits), then --callers threads each making --rounds calls at once
// (throughput in predictions/s, mean batch size, per-call latency).
//
// Exit status: 0 on success, 1 on an error.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/barrier.h"
#include "absl/time/clock.h"
#include "core/cli.h"
#include "spm_service/inference_engine.h"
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
ABSL_FLAG(std::string, mode, "forward", "forward: Network::Predict alone; engine: the inference engine (batching)");
ABSL_FLAG(int, calls, 50, "engine mode: sequential calls timed at batch 1");
ABSL_FLAG(int, callers, 8, "engine mode: concurrent callers for the throughput run");
ABSL_FLAG(int, rounds, 5, "engine mode: calls per concurrent caller");
ABSL_FLAG(int, max_batch, 8, "engine mode: the engine's max_batch");
ABSL_FLAG(double, batch_window_ms, 2.0, "engine mode: the engine's batch_window_ms");
ABSL_FLAG(std::string, device, "auto", "engine mode: the engine's device (auto, cpu, cuda, cuda:N)");
ABSL_FLAG(std::string, markdown, "", "also write the results as a markdown table to this file");

namespace {

std::vector<std::string> markdown_rows;
std::vector<std::string> command_line;

// The 1-, 5- and 15-minute load averages ("?" where /proc has none).
std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string one, five, fifteen;
  if (!(in >> one >> five >> fifteen)) return "?";
  return one + " " + five + " " + fifteen;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  return v[i];
}

predrecon::PointCloud3f RandomCloud(int n, uint64_t seed) {
  std::mt19937 rng(static_cast<uint32_t>(seed));
  std::uniform_real_distribution<float> u(-6.f, 6.f);
  predrecon::PointCloud3f cloud;
  for (int i = 0; i < n; ++i) cloud.points_m.emplace_back(u(rng), u(rng), u(rng) + 6.f);
  return cloud;
}

int MeasureEngine(std::unique_ptr<predrecon::spm::Network> net, const std::string& label) {
  using predrecon::spm::Prediction;
  const int n = absl::GetFlag(FLAGS_input_points), fine = absl::GetFlag(FLAGS_fine_points);
  const double gflop = 2.0 * static_cast<double>(net->ForwardMacs(n, fine)) * 1e-9;
  const uint64_t parameters = net->ParameterCount();
  predrecon::spm::InferenceEngineOptions options;
  options.input_points = n;
  options.fine_points = fine;
  options.threads = absl::GetFlag(FLAGS_threads);
  options.max_batch = absl::GetFlag(FLAGS_max_batch);
  options.batch_window_ms = absl::GetFlag(FLAGS_batch_window_ms);
  options.device = absl::GetFlag(FLAGS_device);
  const auto t_load = std::chrono::steady_clock::now();
  auto created = predrecon::spm::CreateInferenceEngine(std::move(net), options);
  if (!created.ok()) {
    std::fprintf(stderr, "predrecon-bench-spm: %s\n", created.status().ToString().c_str());
    return 1;
  }
  const double startup_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_load).count();
  predrecon::spm::InferenceEngine& engine = **created;
  const predrecon::spm::ModelDescription model = *engine.Describe();

  // Batch 1: one caller, sequential calls.
  std::vector<double> latency, inference, queue, preprocess;
  const predrecon::PointCloud3f cloud = RandomCloud(n, 1);
  for (int i = 0; i < absl::GetFlag(FLAGS_calls); ++i) {
    predrecon::spm::PredictionInput input;
    input.partial_surface = cloud;
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<Prediction> p = engine.Predict(input, predrecon::StopCondition());
    latency.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (!p.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", p.status().ToString().c_str());
      return 1;
    }
    inference.push_back(p->inference_ms);
    queue.push_back(p->queue_ms);
    preprocess.push_back(p->preprocess_ms);
  }

  // Concurrent callers, each with its own cloud.
  const int callers = absl::GetFlag(FLAGS_callers), rounds = absl::GetFlag(FLAGS_rounds);
  std::vector<std::vector<double>> loaded_latency(callers);
  std::vector<std::vector<double>> batch_sizes(callers);
  std::vector<predrecon::PointCloud3f> clouds;
  for (int c = 0; c < callers; ++c) clouds.push_back(RandomCloud(n, 100 + c));
  std::atomic<int> failures{0};
  auto* start = new absl::Barrier(callers + 1);
  std::vector<std::thread> threads;
  for (int c = 0; c < callers; ++c) {
    threads.emplace_back([&, c] {
      if (start->Block()) delete start;
      for (int r = 0; r < rounds; ++r) {
        predrecon::spm::PredictionInput input;
        input.partial_surface = clouds[c];
        const auto t0 = std::chrono::steady_clock::now();
        absl::StatusOr<Prediction> p = engine.Predict(input, predrecon::StopCondition());
        loaded_latency[c].push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        if (!p.ok()) {
          ++failures;
          continue;
        }
        batch_sizes[c].push_back(p->batch_size);
      }
    });
  }
  const auto t_all = std::chrono::steady_clock::now();
  if (start->Block()) delete start;
  for (auto& t : threads) t.join();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_all).count();
  if (failures > 0) {
    std::fprintf(stderr, "predrecon-bench-spm: %d concurrent calls failed\n", failures.load());
    return 1;
  }
  std::vector<double> all_latency, all_batch;
  for (int c = 0; c < callers; ++c) {
    all_latency.insert(all_latency.end(), loaded_latency[c].begin(), loaded_latency[c].end());
    all_batch.insert(all_batch.end(), batch_sizes[c].begin(), batch_sizes[c].end());
  }
  double mean_batch = 0.0;
  for (double b : all_batch) mean_batch += b / all_batch.size();
  const double throughput = callers * rounds / wall_s;
  const predrecon::spm::InferenceEngineStats stats = engine.stats();

  std::printf(
      "%-4s engine: parameters %llu  %.3f GFLOP/cloud  N_C %d  fine %d  device %s  threads %d  window %.1f ms  "
      "start-up %.0f ms\n"
      "     batch 1 (%d calls): latency p50 %.1f ms  p99 %.1f ms  (inference p50 %.1f ms, queue p50 %.2f ms, "
      "preprocess p50 %.2f ms)\n"
      "     %d callers x %d calls: %.1f predictions/s  mean batch %.2f (largest %u)  latency p50 %.1f ms  p99 "
      "%.1f ms\n",
      label.c_str(), static_cast<unsigned long long>(parameters), gflop, n, fine, model.device.c_str(),
      options.threads, options.batch_window_ms, startup_ms, absl::GetFlag(FLAGS_calls), Percentile(latency, 0.5),
      Percentile(latency, 0.99), Percentile(inference, 0.5), Percentile(queue, 0.5), Percentile(preprocess, 0.5),
      callers, rounds, throughput, mean_batch, stats.largest_batch, Percentile(all_latency, 0.5),
      Percentile(all_latency, 0.99));
  markdown_rows.push_back(absl::StrFormat(
      "| %s | %s | %llu | %.3f | %d | %s | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.2f | %.1f |", label,
      model.model_id, static_cast<unsigned long long>(parameters), gflop, n, model.device, options.threads,
      Percentile(latency, 0.5), Percentile(latency, 0.99), Percentile(inference, 0.5), 1000.0 / Percentile(latency, 0.5),
      throughput, mean_batch, Percentile(all_latency, 0.5)));
  return 0;
}

int WriteMarkdown(bool engine) {
  std::string table;
  if (engine) {
    table = absl::StrFormat(
        "| arch | model | parameters | GFLOP/cloud | N_C | device | threads | batch-1 p50 ms | batch-1 p99 ms | "
        "inference p50 ms | batch-1 pred/s | %d callers pred/s | mean batch | %d callers p50 ms |\n"
        "|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        absl::GetFlag(FLAGS_callers), absl::GetFlag(FLAGS_callers));
  } else {
    table =
        "| arch | parameters | GFLOP/cloud | N_in | N_fine | batch | threads | p50 ms | p90 ms | min ms |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  }
  for (const std::string& row : markdown_rows) table += row + "\n";
  // libgomp's barriers spin unless told otherwise: on a shared, loaded
  // machine that decides the figures (OMP_WAIT_POLICY=PASSIVE measured ~15x
  // faster at 2 threads), so the table says which policy produced it.
  const char* wait_policy = std::getenv("OMP_WAIT_POLICY");
  const unsigned cores = std::thread::hardware_concurrency();
  table += absl::StrFormat("\nOMP_WAIT_POLICY=%s, %u hardware threads, load average %s; command: predrecon-bench-spm",
                           wait_policy ? wait_policy : "(unset: libgomp's default, spinning)", cores, LoadAverage());
  for (const std::string& arg : command_line) table += " " + arg;
  table += "\n";
  std::printf("\n%s", table.c_str());
  const std::string path = absl::GetFlag(FLAGS_markdown);
  if (path.empty()) return 0;
  std::ofstream out(path, std::ios::trunc);
  out << table;
  if (!out) {
    std::fprintf(stderr, "predrecon-bench-spm: cannot write %s\n", path.c_str());
    return 1;
  }
  return 0;
}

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
  markdown_rows.push_back(absl::StrFormat("| %s | %llu | %.3f | %d | %d | %d | %d | %.1f | %.1f | %.1f |", label,
                                          static_cast<unsigned long long>(net.ParameterCount()), 2.0 * macs * 1e-9,
                                          n, fine, absl::GetFlag(FLAGS_batch), absl::GetFlag(FLAGS_threads),
                                          ms[ms.size() / 2], ms[ms.size() * 9 / 10], ms.front()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-bench-spm: SPM / PCN parameters, FLOPs and CPU latency",
                              "tools/spm_bench_main.cc");
  for (int i = 1; i < argc; ++i) command_line.emplace_back(argv[i]);
  predrecon::spm::TuneAllocatorForTensors();
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  at::globalContext().setFlushDenormal(absl::GetFlag(FLAGS_flush_denormal));
  const std::string mode = absl::GetFlag(FLAGS_mode);
  if (mode != "forward" && mode != "engine") {
    std::fprintf(stderr, "predrecon-bench-spm: --mode must be forward or engine, got \"%s\"\n", mode.c_str());
    return 1;
  }
  const bool engine = mode == "engine";
  if (!absl::GetFlag(FLAGS_weights).empty()) {
    auto net = predrecon::spm::Network::Load(absl::GetFlag(FLAGS_weights));
    if (!net.ok()) {
      std::fprintf(stderr, "predrecon-bench-spm: %s\n", net.status().ToString().c_str());
      return 1;
    }
    const std::string label = predrecon::spm::ArchitectureName((*net)->options().architecture);
    const int rc = engine ? MeasureEngine(std::move(*net), label) : Measure(**net, label);
    return rc != 0 ? rc : WriteMarkdown(engine);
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
    if ((engine ? MeasureEngine(std::move(*net), name) : Measure(**net, name)) != 0) return 1;
  }
  return WriteMarkdown(engine);
}
