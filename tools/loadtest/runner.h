// predrecon-loadtest's runner: sends a Schedule's requests to a target over
// gRPC (the callback API, one channel and connection per virtual drone, as a
// fleet of real drones would hold) and records every call.
//
// Open loop (cadence, rate): each request is sent at its scheduled time
// whether or not earlier ones have come back, and its latency is measured
// from that scheduled time, not from when it actually left. A loaded client
// that sends late therefore adds its lateness to the latency instead of
// hiding it ("coordinated omission"); how late sends went out is reported
// apart (send_lag). Closed loop: `concurrency` calls in flight; the next
// leaves when one completes, and its latency starts when it is sent.
//
// Thread-safety: RunLoad blocks the calling thread; progress is called from a
// helper thread of RunLoad's.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/grpc/channel_security.h"
#include "tools/loadtest/workload.h"

namespace predrecon::loadtest {

struct CallRecord {
  Rpc rpc = Rpc::kPlan;
  int drone = 0;
  double scheduled_s = 0;   // when it was due (closed loop: when it was sent)
  double sent_s = 0;        // when it left
  double latency_ms = 0;    // completion - scheduled
  int code = 0;             // grpc::StatusCode (0 OK, 4 DEADLINE_EXCEEDED, 14 UNAVAILABLE, ...)
  int64_t response_bytes = 0;
  // A Plan whose map delta the planner lacked the base of, sent again with
  // the whole map (its latency covers both calls, as a drone's cycle would).
  bool whole_map_retry = false;
};

struct Progress {
  double elapsed_s = 0;
  int64_t sent = 0, completed = 0, in_flight = 0, errors = 0;
  // Over the calls completed since the previous report, per Rpc (index by
  // static_cast<int>(Rpc)): count and p50 / p99 latency, ms.
  int64_t recent_count[kRpcCount] = {0, 0};
  double recent_p50_ms[kRpcCount] = {0, 0}, recent_p99_ms[kRpcCount] = {0, 0};
};

struct RunOptions {
  std::string target;                  // HOST:PORT or any gRPC target
  int concurrency = 1;                 // closed loop: calls in flight
  double deadline_ms = 30000;          // each call's deadline from when it is sent
  int max_message_bytes = 256 << 20;   // receive and send limit per channel
  double progress_period_s = 1.0;      // 0: no progress calls
  std::function<void(const Progress&)> progress;
  // Polled between sends; when it turns true no more requests are sent and
  // RunLoad returns once the calls in flight complete.
  const std::atomic<bool>* stop = nullptr;
  // TLS, client certificate, bearer token (docs/security.md): one token for
  // every virtual drone, so a token file for a load test names them all (or *).
  ChannelSecurity security;
  // INVALID_ARGUMENT naming the field.
  absl::Status Validate() const;
};

struct RunResult {
  std::vector<CallRecord> calls;       // in completion order
  double wall_s = 0;                   // from the start to the last completion
  double schedule_end_s = 0;           // when the last request was sent
  bool stopped = false;                // cut short by RunOptions::stop
  std::vector<std::string> first_error_by_code;  // index: code; the first message seen, "" if none
};

// Sends everything `schedule` yields (closed loop: until duration_s of wall
// time or the count). `recordings` must be the ones the schedule was built
// on. Errors: INVALID_ARGUMENT for bad options or an unusable target. Calls
// that fail (UNAVAILABLE for an unreachable target, DEADLINE_EXCEEDED, ...)
// are records, not errors of RunLoad.
absl::StatusOr<RunResult> RunLoad(const RunOptions& options, Schedule* schedule, const std::vector<Recording>& recordings);

}  // namespace predrecon::loadtest
