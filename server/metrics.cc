#include "server/metrics.h"

#include <algorithm>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace predrecon {
namespace {

// "/predrecon.v1.Planner/Plan" -> {"predrecon.v1.Planner", "Plan"}.
std::pair<std::string, std::string> Split(const std::string& method) {
  const std::string m = method.empty() || method[0] != '/' ? method : method.substr(1);
  const std::size_t slash = m.rfind('/');
  if (slash == std::string::npos) return {"unknown", m};
  return {m.substr(0, slash), m.substr(slash + 1)};
}

// A label value with \, " and newlines escaped (the format's rule).
std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || c == '"') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

std::string CodeName(int code) {
  if (code < 0 || code > 16) return absl::StrCat("CODE_", code);
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));  // gRPC's codes are absl's
}

struct Family {
  const char* name;
  const char* help;
  std::vector<double> bounds;
};

const std::vector<Family>& Families() {
  static const std::vector<Family> families = {
      {"predrecon_planner_stage_seconds", "Planner compute per stage (PlannerTimings), seconds.",
       {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0}},
      {"predrecon_spm_batch_size", "Predict calls in the batch a Predict ran in.", {1, 2, 3, 4, 6, 8, 12, 16, 32}},
      {"predrecon_spm_queue_seconds", "A Predict's wait for its batch to form, seconds.",
       {0.0005, 0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0}},
  };
  return families;
}

const Family* FindFamily(const std::string& name) {
  for (const Family& f : Families())
    if (name == f.name) return &f;
  return nullptr;
}

}  // namespace

void RpcMetrics::Observe(const std::string& family, const std::string& labels, double value) {
  const Family* f = FindFamily(family);
  if (f == nullptr) return;
  Histogram& h = histograms_[family][labels];
  if (h.buckets.empty()) h.buckets.assign(f->bounds.size(), 0);
  ++h.count;
  h.sum += value;
  const auto it = std::lower_bound(f->bounds.begin(), f->bounds.end(), value);
  if (it != f->bounds.end()) ++h.buckets[it - f->bounds.begin()];
}

void RpcMetrics::ObservePlan(const v1::PlanResponse& response) {
  const v1::PlannerTimings& t = response.timings();
  const std::pair<const char*, double> stages[] = {
      {"validate", t.validate_ms()},     {"decode", t.decode_ms()},       {"map_sync", t.map_sync_ms()},
      {"uncovered", t.uncovered_ms()},   {"ghpr", t.ghpr_ms()},
      {"clustering", t.clustering_ms()}, {"viewpoints", t.viewpoints_ms()}, {"cost_matrix", t.cost_matrix_ms()},
      {"atsp", t.atsp_ms()},             {"local", t.local_ms()},         {"trajectory", t.trajectory_ms()},
      {"total", t.total_ms()}};
  absl::MutexLock lock(&mu_);
  for (const auto& [stage, ms] : stages)
    Observe("predrecon_planner_stage_seconds", absl::StrCat("stage=\"", stage, "\""), ms / 1000.0);
  switch (t.map_cache()) {
    case v1::MAP_CACHE_MISS: ++map_cache_[0]; break;
    case v1::MAP_CACHE_UPDATED: ++map_cache_[1]; break;
    case v1::MAP_CACHE_REUSED: ++map_cache_[2]; break;
    case v1::MAP_CACHE_OFF: ++map_cache_[3]; break;
    default: break;
  }
}

void RpcMetrics::ObservePredict(const v1::PredictResponse& response) {
  absl::MutexLock lock(&mu_);
  Observe("predrecon_spm_batch_size", "", response.timings().batch_size());
  Observe("predrecon_spm_queue_seconds", "", response.timings().queue_ms() / 1000.0);
}

void RpcMetrics::Started(const std::string& method) {
  absl::MutexLock lock(&mu_);
  Rpc& r = rpcs_[method];
  ++r.started;
  ++r.in_flight;
}

void RpcMetrics::Handled(const std::string& method, int code, double seconds) {
  absl::MutexLock lock(&mu_);
  Rpc& r = rpcs_[method];
  --r.in_flight;
  ++r.handled[code];
  ++r.count;
  r.sum_s += seconds;
  const auto it = std::lower_bound(kBucketsS.begin(), kBucketsS.end(), seconds);
  if (it != kBucketsS.end()) ++r.buckets[it - kBucketsS.begin()];
}

void RpcMetrics::SetAdmissionState(const std::string& service, int64_t running, int64_t queued) {
  absl::MutexLock lock(&mu_);
  Admission& a = admission_[service];
  a.running = running;
  a.queued = queued;
}

void RpcMetrics::AdmissionRefused(const std::string& service, AdmissionRefusal refusal) {
  absl::MutexLock lock(&mu_);
  ++admission_[service].refused[static_cast<std::size_t>(refusal)];
}

std::string RpcMetrics::RenderPrometheusText() const {
  absl::MutexLock lock(&mu_);
  std::string started =
      "# HELP grpc_server_started_total Total number of RPCs started on the server.\n"
      "# TYPE grpc_server_started_total counter\n";
  std::string handled =
      "# HELP grpc_server_handled_total Total number of RPCs completed on the server, regardless of success or "
      "failure.\n# TYPE grpc_server_handled_total counter\n";
  std::string in_flight =
      "# HELP grpc_server_in_flight RPCs started on the server and not yet completed.\n"
      "# TYPE grpc_server_in_flight gauge\n";
  std::string seconds =
      "# HELP grpc_server_handling_seconds Time from the start of an RPC to its status, seconds.\n"
      "# TYPE grpc_server_handling_seconds histogram\n";
  for (const auto& [method, r] : rpcs_) {
    const auto [service, name] = Split(method);
    const std::string labels =
        absl::StrCat("grpc_service=\"", Escape(service), "\",grpc_method=\"", Escape(name), "\"");
    absl::StrAppend(&started, "grpc_server_started_total{", labels, "} ", r.started, "\n");
    absl::StrAppend(&in_flight, "grpc_server_in_flight{", labels, "} ", r.in_flight, "\n");
    for (const auto& [code, n] : r.handled)
      absl::StrAppend(&handled, "grpc_server_handled_total{", labels, ",grpc_code=\"", CodeName(code), "\"} ", n, "\n");
    int64_t cumulative = 0;
    for (std::size_t b = 0; b < kBucketsS.size(); ++b) {
      cumulative += r.buckets[b];
      absl::StrAppend(&seconds, "grpc_server_handling_seconds_bucket{", labels, ",le=\"",
                      absl::StrFormat("%g", kBucketsS[b]), "\"} ", cumulative, "\n");
    }
    absl::StrAppend(&seconds, "grpc_server_handling_seconds_bucket{", labels, ",le=\"+Inf\"} ", r.count, "\n");
    absl::StrAppend(&seconds, "grpc_server_handling_seconds_sum{", labels, "} ", absl::StrFormat("%.9g", r.sum_s),
                    "\n");
    absl::StrAppend(&seconds, "grpc_server_handling_seconds_count{", labels, "} ", r.count, "\n");
  }
  std::string out = absl::StrCat(started, handled, in_flight, seconds);
  for (const Family& f : Families()) {
    auto it = histograms_.find(f.name);
    if (it == histograms_.end()) continue;
    absl::StrAppend(&out, "# HELP ", f.name, " ", f.help, "\n# TYPE ", f.name, " histogram\n");
    for (const auto& [labels, h] : it->second) {
      const std::string sep = labels.empty() ? "" : ",";
      int64_t cumulative = 0;
      for (std::size_t b = 0; b < f.bounds.size(); ++b) {
        cumulative += h.buckets[b];
        absl::StrAppend(&out, f.name, "_bucket{", labels, sep, "le=\"", absl::StrFormat("%g", f.bounds[b]), "\"} ",
                        cumulative, "\n");
      }
      absl::StrAppend(&out, f.name, "_bucket{", labels, sep, "le=\"+Inf\"} ", h.count, "\n");
      const std::string braces = labels.empty() ? "" : absl::StrCat("{", labels, "}");
      absl::StrAppend(&out, f.name, "_sum", braces, " ", absl::StrFormat("%.9g", h.sum), "\n");
      absl::StrAppend(&out, f.name, "_count", braces, " ", h.count, "\n");
    }
  }
  if (map_cache_[0] + map_cache_[1] + map_cache_[2] + map_cache_[3] > 0) {
    absl::StrAppend(&out,
                    "# HELP predrecon_planner_map_cache_total Plans by how the drone's map and ESDF were got: miss "
                    "(built from the snapshot), updated (the cached ESDF updated), reused (the same snapshot), off (no "
                    "per-drone cache).\n# TYPE predrecon_planner_map_cache_total counter\n");
    const char* outcomes[] = {"miss", "updated", "reused", "off"};
    for (int i = 0; i < 4; ++i)
      absl::StrAppend(&out, "predrecon_planner_map_cache_total{outcome=\"", outcomes[i], "\"} ", map_cache_[i], "\n");
  }
  if (!admission_.empty()) {
    std::string depth =
        "# HELP predrecon_admission_queue_depth Calls waiting for an admission slot.\n"
        "# TYPE predrecon_admission_queue_depth gauge\n";
    std::string running =
        "# HELP predrecon_admission_running Calls admitted and running.\n"
        "# TYPE predrecon_admission_running gauge\n";
    std::string refused =
        "# HELP predrecon_admission_rejected_total Calls refused by admission control (RESOURCE_EXHAUSTED), by "
        "reason.\n# TYPE predrecon_admission_rejected_total counter\n";
    for (const auto& [service, a] : admission_) {
      const std::string label = absl::StrCat("service=\"", Escape(service), "\"");
      absl::StrAppend(&depth, "predrecon_admission_queue_depth{", label, "} ", a.queued, "\n");
      absl::StrAppend(&running, "predrecon_admission_running{", label, "} ", a.running, "\n");
      for (AdmissionRefusal r :
           {AdmissionRefusal::kQueueFull, AdmissionRefusal::kDroneLimit, AdmissionRefusal::kQueueTimeout}) {
        absl::StrAppend(&refused, "predrecon_admission_rejected_total{", label, ",reason=\"",
                        AdmissionRefusalName(r), "\"} ", a.refused[static_cast<std::size_t>(r)], "\n");
      }
    }
    absl::StrAppend(&out, depth, running, refused);
  }
  return out;
}

}  // namespace predrecon
