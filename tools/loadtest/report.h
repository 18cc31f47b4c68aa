// predrecon-loadtest's report: per RPC the latency percentiles (p50, p90,
// p99, p99.9, max), throughput, errors by status code and latency over time,
// from a run's call records; written as JSON (report.json), Markdown
// (report.md), a PNG plot of latency over time (latency.png, with
// eval/recon/plot.h) and one CSV row per call (calls.csv).
//
// Latency is of the calls that returned OK, measured from the scheduled send
// time (runner.h); failed calls are counted by code, not in the percentiles.
// Percentiles are nearest-rank (client::Percentile), so p50 <= p90 <= p99 <=
// p99.9 <= max always holds.
//
// Thread-safety: pure functions of their inputs.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "tools/loadtest/runner.h"

namespace predrecon::loadtest {

// What the run was asked to do, echoed into the report.
struct RunDescription {
  std::string target;
  std::string mode;            // cadence, rate, closed
  int drones = 0;
  std::vector<std::string> recordings;  // "path (scene, N cycles)"
  double rate_hz = 0, speed = 1, duration_s = 0, deadline_ms = 0;
  int concurrency = 0;
  int64_t count = 0;
  std::string started_utc;     // e.g. 2026-12-19T19:40:00Z
  std::string host;            // machine and cores, free text
  std::string version;         // program and commit
};

struct LatencySummary {
  int64_t count = 0;
  double mean_ms = 0, p50_ms = 0, p90_ms = 0, p99_ms = 0, p999_ms = 0, max_ms = 0;
};
LatencySummary SummarizeLatency(const std::vector<double>& ms);

struct RpcSummary {
  std::string rpc;                      // "Plan", "Predict" or "all"
  int64_t completed = 0, ok = 0, errors = 0;
  std::map<std::string, int64_t> codes;  // status code name -> calls, OK included
  LatencySummary latency;               // OK calls, from the scheduled time
  LatencySummary send_lag;              // all calls: sent - scheduled
  double ok_per_s = 0;                  // throughput: OK calls / wall time
  double offered_per_s = 0;             // calls sent / time to the last send
  double mean_response_bytes = 0;
  // Plans sent again with the whole map (the planner lacked a delta's base).
  int64_t whole_map_retries = 0;
};

struct TimelineBucket {
  double start_s = 0;                   // by scheduled time
  int64_t completed[kRpcCount] = {0, 0}, errors[kRpcCount] = {0, 0};
  double p50_ms[kRpcCount] = {0, 0}, p99_ms[kRpcCount] = {0, 0}, max_ms[kRpcCount] = {0, 0};
};

struct Report {
  RunDescription run;
  double wall_s = 0;
  bool stopped = false;
  // CPU the load generator itself used (user + system, s), set by the
  // caller: on a machine it shares with the server, this much was not the server's.
  double client_cpu_s = 0;
  std::vector<RpcSummary> rpcs;         // one per RPC that was called, then "all"
  double bucket_s = 1;
  std::vector<TimelineBucket> timeline;
  std::map<std::string, std::string> first_error;  // code name -> first message
};

// `bucket_s` <= 0: about 60 buckets over the run, at least 0.5 s.
Report Summarize(const RunDescription& run, const RunResult& result, double bucket_s = 0);

// The status code's name ("OK", "UNAVAILABLE", ...), as gRPC spells it.
std::string CodeName(int code);

std::string ToJson(const Report& report);
std::string ToMarkdown(const Report& report);
// Per RPC a panel: p50 and p99 (dashed: max) per bucket against time.
// Errors: those of recon::WriteLinePlot.
absl::Status WriteLatencyPlot(const std::string& path, const Report& report);
// rpc,drone,scheduled_s,sent_s,latency_ms,code,response_bytes per call.
std::string CallsCsv(const RunResult& result);

// Writes report.json, report.md, latency.png and calls.csv into `folder`
// (created). UNAVAILABLE when a file cannot be written.
absl::Status WriteReport(const std::string& folder, const Report& report, const RunResult& result);

}  // namespace predrecon::loadtest
