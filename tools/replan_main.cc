// predrecon-replan: replays the planning requests of a recorded mission
// (predrecon-fly --record) against a planner, embedded or remote, several at
// once, and writes the new plans and their timings beside the original ones
// (issue 6). This is how users replan offline on recorded maps, compare
// planner variants on the same requests, and the planner benchmark's input
// (per-stage compute on recorded requests, issue 5).
//
//   predrecon-replan --recording=out/mission/recording.pbrec [--planner=HOST:PORT] [--parallel=2]
//                    [--out=out/replan] [--params='enable_local_mvs: false'] [--repeat=1]
//                    [--markdown=FILE]
//
// Writes to --out: recording.pbrec (the recorded mission with each cycle's
// plan_response and plan_latency_ms replaced by the replanned ones; the
// header's method says so), timings.csv (per cycle: the original and the new
// per-stage compute, latency, status) and summary.md (p50 / p95 per stage,
// original beside new). With --repeat > 1 every request is planned that many
// times and the timings use all runs (the saved plan is the first).
//
// Exit status: 0 on success, 1 on an error, 2 on bad usage.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <google/protobuf/text_format.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/services.h"
#include "core/cli.h"
#include "core/grpc/channel_security_flags.h"
#include "core/recorded_mission.h"

ABSL_FLAG(std::string, recording, "", "recorded mission file (predrecon-fly writes <out>/recording.pbrec)");
ABSL_FLAG(std::string, planner, "", "planner address (HOST:PORT or a gRPC target); empty: an embedded planner");
ABSL_FLAG(std::string, out, "out/replan", "output folder");
ABSL_FLAG(int, parallel, 2, "requests in flight at once");
ABSL_FLAG(int, repeat, 1, "times each request is planned (timings over all runs)");
ABSL_FLAG(double, timeout_s, 30.0, "deadline of each Plan call, seconds");
ABSL_FLAG(std::string, params, "",
          "PlannerParams text format merged into every request's params (e.g. 'enable_local_mvs: false'), to "
          "compare variants on the same requests");
ABSL_FLAG(int, max_cycles, 0, "replan at most this many cycles (0: all)");

namespace {

namespace v1 = predrecon::v1;

// The stages of PlannerTimings, in pipeline order.
// "other": total less the stages (work between them, building the response).
const char* const kStages[] = {"validate", "decode",     "map_sync", "uncovered", "ghpr",       "clustering",
                               "viewpoints", "cost_matrix", "atsp",  "local",     "trajectory", "other", "total"};
constexpr int kStageCount = sizeof(kStages) / sizeof(kStages[0]);

std::vector<double> Stages(const v1::PlannerTimings& t) {
  std::vector<double> s = {t.validate_ms(),  t.decode_ms(),       t.map_sync_ms(), t.uncovered_ms(),
                           t.ghpr_ms(),      t.clustering_ms(),   t.viewpoints_ms(), t.cost_matrix_ms(),
                           t.atsp_ms(),      t.local_ms(),        t.trajectory_ms()};
  double other = t.total_ms();
  for (double ms : s) other -= ms;
  s.push_back(std::max(0.0, other));
  s.push_back(t.total_ms());
  return s;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - i;
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

struct Replanned {
  v1::PlanResponse response;  // the first run's
  std::vector<std::vector<double>> stages;  // per run
  std::vector<double> latency_ms;           // per run, client side
  std::string error;                        // non-empty when a run failed
};

int Run() {
  const std::string recording = absl::GetFlag(FLAGS_recording), out = absl::GetFlag(FLAGS_out);
  if (recording.empty() || out.empty() || absl::GetFlag(FLAGS_parallel) < 1 || absl::GetFlag(FLAGS_repeat) < 1 ||
      !(absl::GetFlag(FLAGS_timeout_s) > 0)) {
    std::fprintf(stderr, "predrecon-replan: need --recording, --out, --parallel >= 1, --repeat >= 1, --timeout_s > 0\n");
    return 2;
  }
  v1::PlannerParams overrides;
  if (!google::protobuf::TextFormat::ParseFromString(absl::GetFlag(FLAGS_params), &overrides)) {
    std::fprintf(stderr, "predrecon-replan: --params is not PlannerParams text format: %s\n",
                 absl::GetFlag(FLAGS_params).c_str());
    return 2;
  }
  auto mission = predrecon::ReadRecordedMission(recording, std::max(0, absl::GetFlag(FLAGS_max_cycles)));
  if (!mission.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s\n", mission.status().ToString().c_str());
    return 1;
  }
  if (!mission->truncated.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s (replanning the %zu cycles before it)\n",
                 mission->truncated.ToString().c_str(), mission->cycles.size());
  }
  const std::vector<v1::RecordedPlanningCycle>& cycles = mission->cycles;
  predrecon::client::ServiceOptions service_options;
  service_options.planner_address = absl::GetFlag(FLAGS_planner);
  service_options.security = predrecon::ChannelSecurityFromFlags();
  if (absl::Status s = service_options.security.Validate(); !s.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  auto services = predrecon::client::MissionServices::Connect(service_options);
  if (!services.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s\n", services.status().ToString().c_str());
    return 1;
  }
  const v1::RecordedMissionHeader& header = mission->header;
  std::printf("replanning %zu cycles of %s (drone %s, scene %s, method %s) on the %s planner, %d in parallel, "
              "%d run%s each\n",
              cycles.size(), recording.c_str(), header.drone_id().c_str(), header.scene().c_str(),
              header.method().c_str(), (*services)->planner_endpoint().c_str(), absl::GetFlag(FLAGS_parallel),
              absl::GetFlag(FLAGS_repeat), absl::GetFlag(FLAGS_repeat) == 1 ? "" : "s");

  // Work: (cycle, run) pairs handed out in order.
  const int repeat = absl::GetFlag(FLAGS_repeat);
  const std::size_t jobs = cycles.size() * repeat;
  std::vector<Replanned> results(cycles.size());
  for (Replanned& r : results) {
    r.stages.resize(repeat);
    r.latency_ms.resize(repeat, 0.0);
  }
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex mu;
  int64_t whole_map_retries = 0;  // map deltas sent again whole (guarded by mu)
  const auto t0 = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (std::size_t job; (job = next.fetch_add(1)) < jobs;) {
      const std::size_t c = job % cycles.size();
      const int run = static_cast<int>(job / cycles.size());
      v1::PlanRequest request = cycles[c].plan_request();
      request.mutable_params()->MergeFrom(overrides);
      request.set_request_id(absl::StrCat(request.request_id(), "/replan", run));
      const auto start = std::chrono::steady_clock::now();
      auto response = (*services)->Plan(request, absl::Seconds(absl::GetFlag(FLAGS_timeout_s)));
      auto ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      if (request.map().has_base() && !response.ok() &&
          response.status().code() == absl::StatusCode::kFailedPrecondition) {
        // A map delta on a snapshot this planner does not hold (replayed out of
        // order, or in parallel): the whole map, as the flight client does.
        *request.mutable_map() = mission->WholeMap(c);
        const auto again = std::chrono::steady_clock::now();
        response = (*services)->Plan(request, absl::Seconds(absl::GetFlag(FLAGS_timeout_s)));
        ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - again).count();
        std::lock_guard<std::mutex> lock(mu);
        ++whole_map_retries;
      }
      {
        std::lock_guard<std::mutex> lock(mu);
        Replanned& r = results[c];
        r.latency_ms[run] = ms;
        if (response.ok()) {
          r.stages[run] = Stages(response->timings());
          if (run == 0) r.response = *response;
        } else if (r.error.empty()) {
          r.error = response.status().ToString();
        }
      }
      const std::size_t n = done.fetch_add(1) + 1;
      if (n % 10 == 0 || n == jobs) {
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("  %zu/%zu plans  %.1f plans/s  ETA %.0f s\n", n, jobs, n / s, s / n * (jobs - n));
        std::fflush(stdout);
      }
    }
  };
  std::vector<std::thread> threads;
  for (int i = 0; i < absl::GetFlag(FLAGS_parallel); ++i) threads.emplace_back(worker);
  for (std::thread& t : threads) t.join();

  // Outputs.
  std::filesystem::create_directories(out);
  v1::RecordedMissionHeader new_header = header;
  new_header.set_method(absl::StrCat(header.method(), " (replanned by predrecon-replan on ",
                                     (*services)->planner_endpoint(),
                                     absl::GetFlag(FLAGS_params).empty() ? "" : ", params: " + absl::GetFlag(FLAGS_params),
                                     ")"));
  new_header.set_writer("predrecon-replan");
  auto writer = predrecon::RecordedMissionWriter::Create(out + "/recording.pbrec", new_header);
  if (!writer.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s\n", writer.status().ToString().c_str());
    return 1;
  }
  std::ofstream csv(out + "/timings.csv");
  csv << "cycle,status,original_status,latency_ms,original_latency_ms";
  for (const char* s : kStages) csv << "," << s << "_ms,original_" << s << "_ms";
  csv << ",error\n";
  std::vector<std::vector<double>> new_stage(kStageCount), old_stage(kStageCount);
  std::vector<double> latencies;
  int failed = 0;
  std::string first_error;
  for (std::size_t c = 0; c < cycles.size(); ++c) {
    v1::RecordedPlanningCycle cycle = cycles[c];
    const Replanned& r = results[c];
    const std::vector<double> old = Stages(cycles[c].plan_response().timings());
    for (int k = 0; k < kStageCount; ++k) old_stage[k].push_back(old[k]);
    for (int run = 0; run < repeat; ++run) {
      if (r.stages[run].empty()) continue;
      for (int k = 0; k < kStageCount; ++k) new_stage[k].push_back(r.stages[run][k]);
      latencies.push_back(r.latency_ms[run]);
    }
    if (!r.error.empty() && failed++ == 0) first_error = r.error;
    // Only answered cycles carry a response: the bases of later map deltas (ReadRecordedMission).
    if (r.error.empty()) {
      *cycle.mutable_plan_response() = r.response;
    } else {
      cycle.clear_plan_response();
    }
    cycle.set_plan_latency_ms(r.latency_ms[0]);
    if (absl::Status s = (*writer)->Append(cycle); !s.ok()) {
      std::fprintf(stderr, "predrecon-replan: %s\n", s.ToString().c_str());
      return 1;
    }
    const std::vector<double> now = r.stages[0].empty() ? std::vector<double>(kStageCount, 0.0) : r.stages[0];
    csv << cycles[c].cycle() << "," << (r.error.empty() ? v1::PlanStatus_Name(r.response.status()) : "ERROR") << ","
        << v1::PlanStatus_Name(cycles[c].plan_response().status()) << "," << r.latency_ms[0] << ","
        << cycles[c].plan_latency_ms();
    for (int k = 0; k < kStageCount; ++k) csv << "," << now[k] << "," << old[k];
    std::string error = r.error;
    std::replace(error.begin(), error.end(), ',', ';');
    std::replace(error.begin(), error.end(), '\n', ' ');
    csv << "," << error << "\n";
  }
  if (absl::Status s = (*writer)->Close(); !s.ok()) {
    std::fprintf(stderr, "predrecon-replan: %s\n", s.ToString().c_str());
    return 1;
  }
  std::string md = absl::StrFormat(
      "Planner compute per stage on %zu recorded requests of %s (%s), %d run%s each, %d in parallel, planner: %s%s.\n\n"
      "| stage | p50 ms | p95 ms | recorded p50 ms | recorded p95 ms |\n|---|---|---|---|---|\n",
      cycles.size(), header.scene(), header.method(), repeat, repeat == 1 ? "" : "s", absl::GetFlag(FLAGS_parallel),
      (*services)->planner_endpoint(),
      absl::GetFlag(FLAGS_params).empty() ? "" : absl::StrCat(", params `", absl::GetFlag(FLAGS_params), "`"));
  for (int k = 0; k < kStageCount; ++k) {
    absl::StrAppendFormat(&md, "| %s | %.2f | %.2f | %.2f | %.2f |\n", kStages[k], Percentile(new_stage[k], 0.5),
                          Percentile(new_stage[k], 0.95), Percentile(old_stage[k], 0.5),
                          Percentile(old_stage[k], 0.95));
  }
  absl::StrAppendFormat(&md, "| round trip (client) | %.2f | %.2f | | |\n", Percentile(latencies, 0.5),
                        Percentile(latencies, 0.95));
  if (whole_map_retries > 0) {
    absl::StrAppendFormat(&md,
                          "\n%d map deltas were sent again as whole maps (the planner lacked their base: replayed "
                          "out of order or in parallel); their round trip is the second call's.\n",
                          whole_map_retries);
  }
  if (failed > 0) {
    absl::StrAppendFormat(&md, "\n%d of %zu requests failed (see timings.csv); the first: %s\n", failed, cycles.size(),
                          first_error);
  }
  std::ofstream(out + "/summary.md") << md;
  std::printf("\n%s\nwrote %s/recording.pbrec, %s/timings.csv, %s/summary.md\n", md.c_str(), out.c_str(), out.c_str(),
              out.c_str());
  return failed == static_cast<int>(cycles.size()) ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-replan: replans a recorded mission offline",
                              "tools/replan_main.cc");
  return Run();
}
