// predrecon-loadtest: the ground station's load test (issue 14, the users'
// ghz). N virtual drones, each with its own drone_id, replay the Plan and
// Predict requests of recorded missions against a running server:
//
//   predrecon-loadtest --target=127.0.0.1:50051 --recordings=out/mission/mission.prmission
//       --drones=4 --mode=cadence [--speed=1] --duration_s=60 [--out=out/loadtest]
//   ... --mode=rate --rate=5 --count=200           (open loop, 5 requests/s in all)
//   ... --mode=closed --concurrency=2 --duration_s=30  (closed loop, 2 in flight)
//
// Progress goes to stderr once a second; the report to --out (report.json,
// report.md, latency.png, calls.csv) and the Markdown table to stdout.
// docs/loadtest.md explains the modes, the measurement and an example run.
//
// Exit status: 0 when every request returned OK, 3 when some failed (the
// report says which and why), 1 on an error before or after the run, 2 on
// bad usage.
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/cli.h"
#include "core/grpc/channel_security_flags.h"
#include "tools/loadtest/report.h"
#include "tools/loadtest/runner.h"
#include "tools/loadtest/workload.h"

#include "git_rev.h"  // PREDRECON_LOADTEST_GIT_REV, written at build time (git_rev.cmake)

ABSL_FLAG(std::string, target, "", "server address, HOST:PORT (or any gRPC target)");
ABSL_FLAG(std::string, recordings, "",
          "comma-separated recorded missions (predrecon-fly writes OUT/mission.prmission); drone d replays the "
          "(d mod count)-th");
ABSL_FLAG(int, drones, 2, "virtual drones, each with its own drone_id, connection and place in its recording");
ABSL_FLAG(std::string, mode, "cadence",
          "cadence: each drone at its recording's timestamps (open loop); rate: --rate requests/s in all (open "
          "loop); closed: --concurrency calls in flight (closed loop)");
ABSL_FLAG(double, rate, 0, "rate mode: requests a second, all drones together");
ABSL_FLAG(int, concurrency, 0, "closed mode: calls in flight (0: one per drone)");
ABSL_FLAG(double, speed, 1.0, "cadence mode: replay this many times faster than recorded");
ABSL_FLAG(double, stagger_s, -1,
          "cadence mode: drone d starts d * stagger_s later (< 0: drones spread over one mean cycle interval)");
ABSL_FLAG(double, duration_s, 0, "send for this long, seconds (0: no time bound; then --count bounds the run)");
ABSL_FLAG(int64_t, count, 0, "send at most this many requests in all (0: no count bound)");
ABSL_FLAG(double, deadline_ms, 30000, "deadline of each call, milliseconds from its send");
ABSL_FLAG(std::string, rpcs, "plan,predict", "which recorded requests to send: plan, predict or both");
ABSL_FLAG(double, predict_period_s, 0,
          "also resend each cycle's PredictRequest every this many seconds of mission time until the next cycle, as "
          "the flight client predicts (predrecon-fly --predict_period_s, 2 s); 0: one Predict per recorded cycle");
ABSL_FLAG(bool, snapshot_deltas, true,
          "send Plan maps as recorded (deltas on the drone's previous answered request, the whole map when the "
          "planner lacks the base, as predrecon-fly does); false: the whole map in every Plan");
ABSL_FLAG(int, max_cycles, 0, "use at most this many cycles of each recording (0: all)");
ABSL_FLAG(std::string, out, "out/loadtest", "report folder (report.json, report.md, latency.png, calls.csv)");
ABSL_FLAG(double, progress_period_s, 1.0, "seconds between progress lines on stderr (0: none)");
ABSL_FLAG(double, bucket_s, 0, "width of the latency-over-time buckets, seconds (0: about 60 over the run)");
ABSL_FLAG(std::string, drone_prefix, "loadtest-drone-", "drone d sends drone_id <prefix><d>");
ABSL_FLAG(int, max_message_mb, 256, "largest message either way, MiB");

namespace {

namespace lt = predrecon::loadtest;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

std::string HostDescription() {
  char name[256] = {0};
  gethostname(name, sizeof(name) - 1);
  std::string cpu;
  std::ifstream info("/proc/cpuinfo");
  for (std::string line; std::getline(info, line);) {
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  return absl::StrCat(name, ", ", std::thread::hardware_concurrency(), " cores", cpu.empty() ? "" : ", " + cpu);
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

int Run() {
  lt::ScheduleOptions schedule_options;
  auto mode = lt::ParseMode(absl::GetFlag(FLAGS_mode));
  if (!mode.ok()) {
    std::fprintf(stderr, "predrecon-loadtest: --%s\n", std::string(mode.status().message()).c_str());
    return 2;
  }
  schedule_options.mode = *mode;
  schedule_options.drones = absl::GetFlag(FLAGS_drones);
  schedule_options.rate_hz = absl::GetFlag(FLAGS_rate);
  schedule_options.speed = absl::GetFlag(FLAGS_speed);
  schedule_options.stagger_s = absl::GetFlag(FLAGS_stagger_s);
  schedule_options.duration_s = absl::GetFlag(FLAGS_duration_s);
  schedule_options.count = absl::GetFlag(FLAGS_count);
  schedule_options.drone_prefix = absl::GetFlag(FLAGS_drone_prefix);
  lt::RunOptions run_options;
  run_options.target = absl::GetFlag(FLAGS_target);
  run_options.security = predrecon::ChannelSecurityFromFlags();
  run_options.concurrency =
      absl::GetFlag(FLAGS_concurrency) > 0 ? absl::GetFlag(FLAGS_concurrency) : std::max(1, schedule_options.drones);
  run_options.deadline_ms = absl::GetFlag(FLAGS_deadline_ms);
  run_options.max_message_bytes = absl::GetFlag(FLAGS_max_message_mb) << 20;
  run_options.progress_period_s = absl::GetFlag(FLAGS_progress_period_s);
  run_options.stop = &g_stop;
  lt::WorkloadOptions workload;
  workload.plan = workload.predict = false;
  for (absl::string_view rpc : absl::StrSplit(absl::GetFlag(FLAGS_rpcs), ',', absl::SkipEmpty())) {
    if (rpc == "plan") {
      workload.plan = true;
    } else if (rpc == "predict") {
      workload.predict = true;
    } else {
      std::fprintf(stderr, "predrecon-loadtest: --rpcs: \"%s\" is not plan or predict\n", std::string(rpc).c_str());
      return 2;
    }
  }
  workload.max_cycles = static_cast<std::size_t>(std::max(0, absl::GetFlag(FLAGS_max_cycles)));
  workload.predict_period_s = absl::GetFlag(FLAGS_predict_period_s);
  workload.snapshot_deltas = absl::GetFlag(FLAGS_snapshot_deltas);
  const std::vector<std::string> paths =
      absl::StrSplit(absl::GetFlag(FLAGS_recordings), ',', absl::SkipEmpty());
  absl::Status usage = schedule_options.Validate();
  if (usage.ok()) usage = run_options.Validate();
  if (usage.ok() && paths.empty()) usage = absl::InvalidArgumentError("recordings: give at least one");
  if (usage.ok() && !workload.plan && !workload.predict) usage = absl::InvalidArgumentError("rpcs: empty");
  if (usage.ok() && !(workload.predict_period_s >= 0))
    usage = absl::InvalidArgumentError("predict_period_s: must not be negative");
  if (absl::GetFlag(FLAGS_max_message_mb) < 1 || absl::GetFlag(FLAGS_max_message_mb) > 2047)
    usage = absl::InvalidArgumentError("max_message_mb: 1 to 2047");
  if (!usage.ok()) {
    std::fprintf(stderr, "predrecon-loadtest: --%s (--help lists the flags)\n", std::string(usage.message()).c_str());
    return 2;
  }

  std::vector<lt::Recording> recordings;
  lt::RunDescription run;
  for (const std::string& path : paths) {
    absl::Status truncated;
    auto r = lt::LoadRecording(path, workload, &truncated);
    if (!r.ok()) {
      std::fprintf(stderr, "predrecon-loadtest: %s\n", r.status().ToString().c_str());
      return 1;
    }
    if (!truncated.ok()) {
      std::fprintf(stderr, "predrecon-loadtest: %s (using the %d cycles before it)\n", truncated.ToString().c_str(),
                   static_cast<int>(r->cycles));
    }
    run.recordings.push_back(absl::StrFormat("%s (%s, %d cycles, %d requests over %.1f s)", path, r->scene, r->cycles,
                                             r->calls.size(), r->span_s));
    recordings.push_back(std::move(*r));
  }
  run.target = run_options.target;
  run.mode = lt::ModeName(schedule_options.mode);
  run.drones = schedule_options.drones;
  run.rate_hz = schedule_options.mode == lt::Mode::kRate ? schedule_options.rate_hz : 0;
  run.concurrency = schedule_options.mode == lt::Mode::kClosed ? run_options.concurrency : 0;
  run.speed = schedule_options.speed;
  run.duration_s = schedule_options.duration_s;
  run.count = schedule_options.count;
  run.deadline_ms = run_options.deadline_ms;
  run.started_utc = UtcNow();
  run.host = HostDescription();
  run.version = "predrecon-loadtest git " PREDRECON_LOADTEST_GIT_REV;

  std::fprintf(stderr, "predrecon-loadtest: %d drone%s against %s, mode %s; %s\n", run.drones,
               run.drones == 1 ? "" : "s", run.target.c_str(), run.mode.c_str(), run.recordings.front().c_str());
  run_options.progress = [](const lt::Progress& p) {
    std::string line = absl::StrFormat("  %6.1f s  sent %d  done %d  in flight %d  errors %d", p.elapsed_s, p.sent,
                                       p.completed, p.in_flight, p.errors);
    for (lt::Rpc rpc : {lt::Rpc::kPlan, lt::Rpc::kPredict}) {
      const int k = static_cast<int>(rpc);
      if (p.recent_count[k] > 0)
        absl::StrAppendFormat(&line, "  %s p50 %.0f / p99 %.0f ms", lt::RpcName(rpc), p.recent_p50_ms[k],
                              p.recent_p99_ms[k]);
    }
    std::fprintf(stderr, "%s\n", line.c_str());
  };
  struct sigaction action {};
  action.sa_handler = OnSignal;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  lt::Schedule schedule(schedule_options, &recordings);
  auto result = lt::RunLoad(run_options, &schedule, recordings);
  if (!result.ok()) {
    std::fprintf(stderr, "predrecon-loadtest: %s\n", result.status().ToString().c_str());
    return 1;
  }
  lt::Report report = lt::Summarize(run, *result, absl::GetFlag(FLAGS_bucket_s));
  rusage usage_self{};
  getrusage(RUSAGE_SELF, &usage_self);
  report.client_cpu_s = usage_self.ru_utime.tv_sec + usage_self.ru_utime.tv_usec * 1e-6 + usage_self.ru_stime.tv_sec +
                        usage_self.ru_stime.tv_usec * 1e-6;
  const std::string out = absl::GetFlag(FLAGS_out);
  if (absl::Status s = lt::WriteReport(out, report, *result); !s.ok()) {
    std::fprintf(stderr, "predrecon-loadtest: %s\n", s.ToString().c_str());
    return 1;
  }
  std::printf("%s\nwrote %s/report.json, report.md, latency.png, calls.csv\n", lt::ToMarkdown(report).c_str(),
              out.c_str());
  return report.rpcs.back().errors > 0 || report.rpcs.back().completed == 0 ? 3 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-loadtest: replays recorded missions as N drones against a server",
                              "tools/loadtest/main.cc");
  return Run();
}
