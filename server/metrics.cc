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

}  // namespace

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
  return absl::StrCat(started, handled, in_flight, seconds);
}

}  // namespace predrecon
