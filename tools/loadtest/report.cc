#include "tools/loadtest/report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "client/report.h"
#include "eval/recon/plot.h"

namespace predrecon::loadtest {

std::string CodeName(int code) {
  if (code < 0 || code > 16) return absl::StrCat("CODE_", code);
  // gRPC's codes are absl's (both follow google.rpc.Code).
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

LatencySummary SummarizeLatency(const std::vector<double>& ms) {
  LatencySummary s;
  s.count = static_cast<int64_t>(ms.size());
  if (ms.empty()) return s;
  std::vector<double> v = ms;
  std::sort(v.begin(), v.end());
  s.mean_ms = std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  s.p50_ms = client::Percentile(v, 50);
  s.p90_ms = client::Percentile(v, 90);
  s.p99_ms = client::Percentile(v, 99);
  s.p999_ms = client::Percentile(v, 99.9);
  s.max_ms = v.back();
  return s;
}

namespace {

RpcSummary SummarizeRpc(const std::string& name, const std::vector<const CallRecord*>& calls, double wall_s) {
  RpcSummary s;
  s.rpc = name;
  std::vector<double> ok_ms, lag_ms;
  double bytes = 0, last_send_s = 0;
  for (const CallRecord* c : calls) {
    ++s.completed;
    ++s.codes[CodeName(c->code)];
    s.whole_map_retries += c->whole_map_retry;
    lag_ms.push_back(std::max(0.0, (c->sent_s - c->scheduled_s) * 1000.0));
    last_send_s = std::max(last_send_s, c->sent_s);
    if (c->code == 0) {
      ++s.ok;
      ok_ms.push_back(c->latency_ms);
      bytes += c->response_bytes;
    } else {
      ++s.errors;
    }
  }
  s.latency = SummarizeLatency(ok_ms);
  s.send_lag = SummarizeLatency(lag_ms);
  s.ok_per_s = wall_s > 0 ? s.ok / wall_s : 0;
  s.offered_per_s = last_send_s > 0 ? s.completed / last_send_s : 0;
  s.mean_response_bytes = s.ok > 0 ? bytes / s.ok : 0;
  return s;
}

}  // namespace

Report Summarize(const RunDescription& run, const RunResult& result, double bucket_s) {
  Report r;
  r.run = run;
  r.wall_s = result.wall_s;
  r.stopped = result.stopped;
  std::vector<const CallRecord*> by_rpc[kRpcCount], all;
  double last_scheduled_s = 0;
  for (const CallRecord& c : result.calls) {
    by_rpc[static_cast<int>(c.rpc)].push_back(&c);
    all.push_back(&c);
    last_scheduled_s = std::max(last_scheduled_s, c.scheduled_s);
  }
  for (Rpc rpc : {Rpc::kPlan, Rpc::kPredict}) {
    if (!by_rpc[static_cast<int>(rpc)].empty())
      r.rpcs.push_back(SummarizeRpc(RpcName(rpc), by_rpc[static_cast<int>(rpc)], result.wall_s));
  }
  r.rpcs.push_back(SummarizeRpc("all", all, result.wall_s));

  r.bucket_s = bucket_s > 0 ? bucket_s : std::max(0.5, std::ceil(last_scheduled_s / 60.0 * 2) / 2);
  const std::size_t buckets = static_cast<std::size_t>(last_scheduled_s / r.bucket_s) + 1;
  std::vector<std::vector<double>> ms(buckets * kRpcCount);
  r.timeline.resize(result.calls.empty() ? 0 : buckets);
  for (std::size_t b = 0; b < r.timeline.size(); ++b) r.timeline[b].start_s = b * r.bucket_s;
  for (const CallRecord& c : result.calls) {
    const std::size_t b = std::min(buckets - 1, static_cast<std::size_t>(c.scheduled_s / r.bucket_s));
    const int k = static_cast<int>(c.rpc);
    ++r.timeline[b].completed[k];
    if (c.code != 0) {
      ++r.timeline[b].errors[k];
    } else {
      ms[b * kRpcCount + k].push_back(c.latency_ms);
    }
  }
  for (std::size_t b = 0; b < r.timeline.size(); ++b) {
    for (int k = 0; k < kRpcCount; ++k) {
      const LatencySummary s = SummarizeLatency(ms[b * kRpcCount + k]);
      r.timeline[b].p50_ms[k] = s.p50_ms;
      r.timeline[b].p99_ms[k] = s.p99_ms;
      r.timeline[b].max_ms[k] = s.max_ms;
    }
  }
  for (std::size_t code = 0; code < result.first_error_by_code.size(); ++code) {
    if (!result.first_error_by_code[code].empty())
      r.first_error[CodeName(static_cast<int>(code))] = result.first_error_by_code[code];
  }
  return r;
}

namespace {

void AddLatency(client::JsonWriter& j, const std::string& key, const LatencySummary& s) {
  j.BeginObject(key)
      .Add("count", s.count)
      .Add("mean", s.mean_ms)
      .Add("p50", s.p50_ms)
      .Add("p90", s.p90_ms)
      .Add("p99", s.p99_ms)
      .Add("p99_9", s.p999_ms)
      .Add("max", s.max_ms)
      .EndObject();
}

}  // namespace

std::string ToJson(const Report& r) {
  client::JsonWriter j;
  j.BeginObject();
  j.BeginObject("run")
      .Add("target", r.run.target)
      .Add("mode", r.run.mode)
      .Add("drones", r.run.drones)
      .Add("rate_hz", r.run.rate_hz)
      .Add("concurrency", r.run.concurrency)
      .Add("speed", r.run.speed)
      .Add("duration_s", r.run.duration_s)
      .Add("count", r.run.count)
      .Add("deadline_ms", r.run.deadline_ms)
      .Add("started_utc", r.run.started_utc)
      .Add("host", r.run.host)
      .Add("version", r.run.version);
  j.BeginArray("recordings");
  for (const std::string& s : r.run.recordings) j.Value(s);
  j.EndArray().EndObject();
  j.Add("wall_s", r.wall_s).Add("stopped", r.stopped).Add("client_cpu_s", r.client_cpu_s);
  j.Add("latency_note", "ms of OK calls from the scheduled send time; failed calls are in codes");
  j.BeginObject("rpcs");
  for (const RpcSummary& s : r.rpcs) {
    j.BeginObject(s.rpc).Add("completed", s.completed).Add("ok", s.ok).Add("errors", s.errors);
    j.BeginObject("codes");
    for (const auto& [code, n] : s.codes) j.Add(code, n);
    j.EndObject();
    AddLatency(j, "latency_ms", s.latency);
    AddLatency(j, "send_lag_ms", s.send_lag);
    j.Add("ok_per_s", s.ok_per_s).Add("offered_per_s", s.offered_per_s).Add("mean_response_bytes",
                                                                             s.mean_response_bytes);
    j.Add("whole_map_retries", s.whole_map_retries);
    j.EndObject();
  }
  j.EndObject();
  j.BeginObject("first_error");
  for (const auto& [code, message] : r.first_error) j.Add(code, message);
  j.EndObject();
  j.Add("bucket_s", r.bucket_s);
  j.BeginArray("timeline");
  for (const TimelineBucket& b : r.timeline) {
    j.BeginObject().Add("start_s", b.start_s);
    for (Rpc rpc : {Rpc::kPlan, Rpc::kPredict}) {
      const int k = static_cast<int>(rpc);
      if (b.completed[k] == 0) continue;
      j.BeginObject(RpcName(rpc))
          .Add("completed", b.completed[k])
          .Add("errors", b.errors[k])
          .Add("p50_ms", b.p50_ms[k])
          .Add("p99_ms", b.p99_ms[k])
          .Add("max_ms", b.max_ms[k])
          .EndObject();
    }
    j.EndObject();
  }
  j.EndArray();
  j.EndObject();
  return j.str();
}

std::string ToMarkdown(const Report& r) {
  std::string md = absl::StrFormat(
      "predrecon-loadtest against %s: %d drone%s, mode %s", r.run.target, r.run.drones, r.run.drones == 1 ? "" : "s",
      r.run.mode);
  if (r.run.mode == "rate") absl::StrAppendFormat(&md, " at %.3g requests/s", r.run.rate_hz);
  if (r.run.mode == "closed") absl::StrAppendFormat(&md, " with %d in flight", r.run.concurrency);
  if (r.run.mode == "cadence" && r.run.speed != 1) absl::StrAppendFormat(&md, " at %.3gx speed", r.run.speed);
  if (r.run.duration_s > 0) absl::StrAppendFormat(&md, ", %.4g s", r.run.duration_s);
  if (r.run.count > 0) absl::StrAppendFormat(&md, ", at most %d requests", r.run.count);
  absl::StrAppendFormat(&md,
                        ", deadline %.6g ms%s. Recordings: %s. Started %s on %s (%s); %.2f s of wall time, %.2f s of "
                        "CPU in the load generator.\n\n",
                        r.run.deadline_ms, r.stopped ? " (stopped early)" : "", absl::StrJoin(r.run.recordings, "; "),
                        r.run.started_utc, r.run.host, r.run.version, r.wall_s, r.client_cpu_s);
  md +=
      "| RPC | calls | OK | errors | p50 ms | p90 ms | p99 ms | p99.9 ms | max ms | mean ms | OK/s | send lag p99 ms |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const RpcSummary& s : r.rpcs) {
    absl::StrAppendFormat(&md, "| %s | %d | %d | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.2f | %.1f |\n", s.rpc,
                          s.completed, s.ok, s.errors, s.latency.p50_ms, s.latency.p90_ms, s.latency.p99_ms,
                          s.latency.p999_ms, s.latency.max_ms, s.latency.mean_ms, s.ok_per_s, s.send_lag.p99_ms);
  }
  md += "\nLatency: OK calls, from the scheduled send time (open loop) or the send (closed loop).\n";
  for (const RpcSummary& s : r.rpcs) {
    if (s.rpc != "all" && s.whole_map_retries > 0)
      absl::StrAppendFormat(&md,
                            "\n%d %s calls sent their map delta again as the whole map (the planner lacked the base); "
                            "their latency covers both calls.\n",
                            s.whole_map_retries, s.rpc);
  }
  bool any_error = false;
  for (const RpcSummary& s : r.rpcs) any_error = any_error || s.errors > 0;
  if (any_error) {
    md += "\n| RPC | status code | calls |\n|---|---|---|\n";
    for (const RpcSummary& s : r.rpcs) {
      if (s.rpc == "all") continue;
      for (const auto& [code, n] : s.codes) absl::StrAppendFormat(&md, "| %s | %s | %d |\n", s.rpc, code, n);
    }
    md += "\nFirst message per code:\n";
    for (const auto& [code, message] : r.first_error) absl::StrAppendFormat(&md, "- %s: %s\n", code, message);
  }
  return md;
}

absl::Status WriteLatencyPlot(const std::string& path, const Report& r) {
  std::vector<recon::PlotPanel> panels;
  double y_max = 1;
  for (Rpc rpc : {Rpc::kPlan, Rpc::kPredict}) {
    const int k = static_cast<int>(rpc);
    recon::PlotSeries p50{"p50", {31, 119, 180}, {}, {}, false}, p99{"p99", {214, 39, 40}, {}, {}, false},
        max{"max", {120, 120, 120}, {}, {}, true};
    for (const TimelineBucket& b : r.timeline) {
      if (b.completed[k] == b.errors[k]) continue;  // no OK call in this bucket
      const double t = b.start_s + r.bucket_s / 2;
      p50.x.push_back(t), p50.y.push_back(b.p50_ms[k]);
      p99.x.push_back(t), p99.y.push_back(b.p99_ms[k]);
      max.x.push_back(t), max.y.push_back(b.max_ms[k]);
      y_max = std::max(y_max, b.max_ms[k]);
    }
    if (p50.x.empty()) continue;
    recon::PlotPanel panel;
    panel.title = absl::StrCat(RpcName(rpc), " latency, ", r.run.drones, " drones, ", r.run.mode);
    panel.series = {p50, p99, max};
    panels.push_back(std::move(panel));
  }
  if (panels.empty()) {
    // Nothing succeeded: an empty panel says so rather than no file.
    recon::PlotPanel panel;
    panel.title = "no call returned OK";
    panels.push_back(std::move(panel));
  }
  recon::PlotOptions options;
  options.x_label = "scheduled time, s";
  options.y_label = "latency, ms";
  options.y_max = y_max * 1.1;
  options.x_max = std::max(r.bucket_s, r.timeline.empty() ? 1.0 : r.timeline.back().start_s + r.bucket_s);
  return recon::WriteLinePlot(path, panels, options);
}

std::string CallsCsv(const RunResult& result) {
  std::string csv = "rpc,drone,scheduled_s,sent_s,latency_ms,code,response_bytes\n";
  for (const CallRecord& c : result.calls) {
    absl::StrAppendFormat(&csv, "%s,%d,%.6f,%.6f,%.3f,%s,%d\n", RpcName(c.rpc), c.drone, c.scheduled_s, c.sent_s,
                          c.latency_ms, CodeName(c.code), c.response_bytes);
  }
  return csv;
}

absl::Status WriteReport(const std::string& folder, const Report& report, const RunResult& result) {
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", folder, ": ", ec.message()));
  for (const auto& [name, text] : {std::pair<std::string, std::string>{"report.json", ToJson(report)},
                                  {"report.md", ToMarkdown(report)},
                                  {"calls.csv", CallsCsv(result)}}) {
    std::ofstream out(folder + "/" + name);
    out << text;
    if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", folder, "/", name));
  }
  return WriteLatencyPlot(folder + "/latency.png", report);
}

}  // namespace predrecon::loadtest
