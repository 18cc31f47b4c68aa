// absl::Status -> grpc::Status, and a StopCondition from a server call.
// Header-only so that core itself never links gRPC; only adapters include it.
#pragma once

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "core/stop_condition.h"

namespace predrecon {

// absl and gRPC share the canonical code numbers.
inline grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

// Stops at the call's deadline (if any) or when the client cancels. The
// cancellation is asked of gRPC at most once a millisecond: IsCancelled()
// takes the call's lock, and the planner's loops poll far more often than
// that (an ATSP solve polls once per kick, thousands of times; asked every
// time, the lock's futex calls cost more than the search itself).
inline StopCondition StopConditionFor(const grpc::ServerContext* context) {
  const auto deadline = context->deadline();
  const absl::Time when = deadline == std::chrono::system_clock::time_point::max()
                              ? absl::InfiniteFuture()
                              : absl::FromChrono(deadline);
  struct Poll {
    std::atomic<int64_t> next_ns{0};
    std::atomic<bool> cancelled{false};
  };
  auto poll = std::make_shared<Poll>();
  return StopCondition(when, [context, poll] {
    if (poll->cancelled.load(std::memory_order_relaxed)) return true;
    const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::steady_clock::now().time_since_epoch())
                            .count();
    int64_t next = poll->next_ns.load(std::memory_order_relaxed);
    if (now < next || !poll->next_ns.compare_exchange_strong(next, now + 1000000)) return false;
    if (!context->IsCancelled()) return false;
    poll->cancelled.store(true, std::memory_order_relaxed);
    return true;
  });
}

}  // namespace predrecon
