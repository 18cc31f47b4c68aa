// When a long computation must stop: a deadline, an external cancellation, or
// both (after OMPL's PlannerTerminationCondition). Algorithms poll it; gRPC
// adapters build it from the call's deadline and cancellation, so the
// algorithm libraries never see gRPC.
#pragma once

#include <functional>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace predrecon {

class StopCondition {
 public:
  // Never stops.
  StopCondition() = default;
  // Stops at `deadline`, or as soon as `cancelled()` returns true.
  // `cancelled` must be thread-safe and cheap; it may be empty.
  explicit StopCondition(absl::Time deadline, std::function<bool()> cancelled = {})
      : deadline_(deadline), cancelled_(std::move(cancelled)) {}

  static StopCondition WithTimeout(absl::Duration timeout) {
    return StopCondition(absl::Now() + timeout);
  }

  absl::Time deadline() const { return deadline_; }
  bool HasDeadline() const { return deadline_ != absl::InfiniteFuture(); }

  bool Cancelled() const { return cancelled_ && cancelled_(); }
  bool DeadlinePassed() const { return HasDeadline() && absl::Now() >= deadline_; }
  bool ShouldStop() const { return DeadlinePassed() || Cancelled(); }

  // OK while the computation may go on; else CANCELLED or DEADLINE_EXCEEDED,
  // with `what` (e.g. "planning") in the message.
  absl::Status Check(const char* what = "computation") const {
    if (Cancelled()) return absl::CancelledError(std::string(what) + " cancelled by the caller");
    if (DeadlinePassed()) {
      return absl::DeadlineExceededError(std::string(what) + " did not finish before the deadline");
    }
    return absl::OkStatus();
  }

 private:
  absl::Time deadline_ = absl::InfiniteFuture();
  std::function<bool()> cancelled_;
};

}  // namespace predrecon
