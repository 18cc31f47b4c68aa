// absl::Status -> grpc::Status, and a StopCondition from a server call.
// Header-only so that core itself never links gRPC; only adapters include it.
#pragma once

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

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

// Stops at the call's deadline (if any) or when the client cancels.
inline StopCondition StopConditionFor(const grpc::ServerContext* context) {
  const auto deadline = context->deadline();
  const absl::Time when = deadline == std::chrono::system_clock::time_point::max()
                              ? absl::InfiniteFuture()
                              : absl::FromChrono(deadline);
  return StopCondition(when, [context] { return context->IsCancelled(); });
}

}  // namespace predrecon
