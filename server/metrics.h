// Server metrics in Prometheus text format (issue 14, item 6): per RPC the
// calls started, the calls handled by status code, a histogram of handling
// time and the calls in flight, under the names go-grpc-prometheus uses so
// existing dashboards apply:
//
//   grpc_server_started_total{grpc_service,grpc_method}             counter
//   grpc_server_handled_total{grpc_service,grpc_method,grpc_code}   counter
//   grpc_server_handling_seconds{grpc_service,grpc_method}          histogram
//   grpc_server_in_flight{grpc_service,grpc_method}                 gauge
//
// and from the responses the services send (their timings):
//
//   predrecon_planner_stage_seconds{stage}    histogram  PlannerTimings per stage, "total" included
//   predrecon_spm_batch_size                  histogram  requests in the batch a Predict ran in
//   predrecon_spm_queue_seconds               histogram  a Predict's wait for its batch
//   predrecon_planner_map_cache_total{outcome} counter    plans by how the drone's map and ESDF were got
//                                                         (miss, updated, reused, off: PlannerTimings.map_cache)
//
// and from admission control (admission.h), per service with it on:
//
//   predrecon_admission_queue_depth{service}          gauge    calls waiting for a slot
//   predrecon_admission_running{service}              gauge    calls admitted and running
//   predrecon_admission_rejected_total{service,reason} counter calls refused (queue_full, drone_limit, queue_timeout)
//
// RpcMetrics is the registry (no gRPC here); MakeMetricsInterceptorFactory
// (metrics_interceptor.h) feeds it from every call, and MetricsHttpServer
// (metrics_http.h) serves RenderPrometheusText on its own port.
//
// Thread-safety: every method may be called from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "predrecon/v1/planner.pb.h"
#include "predrecon/v1/spm.pb.h"
#include "server/admission.h"

namespace predrecon {

class RpcMetrics {
 public:
  // Upper bounds of the handling-time buckets, seconds (+Inf is implied).
  static constexpr std::array<double, 14> kBucketsS = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                                       0.25,  0.5,    1.0,   2.5,  5.0,   10.0, 30.0};

  // `method` is the gRPC path, "/predrecon.v1.Planner/Plan".
  void Started(const std::string& method);
  // `code`: the grpc::StatusCode the call ended with; `seconds` from its start.
  void Handled(const std::string& method, int code, double seconds);

  // From a response about to be sent (OK calls only).
  void ObservePlan(const v1::PlanResponse& response);
  void ObservePredict(const v1::PredictResponse& response);

  // Admission control of `service` ("predrecon.v1.Planner"): its current
  // state, and a refused call (AdmissionObserver's two events).
  void SetAdmissionState(const std::string& service, int64_t running, int64_t queued);
  void AdmissionRefused(const std::string& service, AdmissionRefusal refusal);

  // The text exposition format, version 0.0.4.
  std::string RenderPrometheusText() const;

 private:
  struct Histogram {
    std::vector<int64_t> buckets;  // per bound, not cumulative
    int64_t count = 0;
    double sum = 0;
  };
  void Observe(const std::string& family, const std::string& labels, double value) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  struct Rpc {
    int64_t started = 0;
    int64_t in_flight = 0;
    std::map<int, int64_t> handled;  // by code
    std::array<int64_t, kBucketsS.size()> buckets{};  // not cumulative
    int64_t count = 0;
    double sum_s = 0;
  };
  mutable absl::Mutex mu_;
  std::map<std::string, Rpc> rpcs_ ABSL_GUARDED_BY(mu_);
  // family -> labels ("" or 'stage="atsp"') -> histogram.
  std::map<std::string, std::map<std::string, Histogram>> histograms_ ABSL_GUARDED_BY(mu_);
  struct Admission {
    int64_t running = 0;
    int64_t queued = 0;
    std::array<int64_t, 3> refused{};  // by AdmissionRefusal
  };
  std::map<std::string, Admission> admission_ ABSL_GUARDED_BY(mu_);
  // Plans by MapCacheOutcome: miss, updated, reused, off.
  std::array<int64_t, 4> map_cache_ ABSL_GUARDED_BY(mu_) = {0, 0, 0, 0};

};

}  // namespace predrecon
