// Combines the caller's StopCondition with the solver's own time budget, and
// remembers which of the two ended the search. Private to planner_service/tsp.
#pragma once

#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "core/stop_condition.h"

namespace predrecon::planner::internal {

class StopPoller {
 public:
  enum class Reason { kNone, kBudget, kStopCondition };

  StopPoller(const StopCondition& stop, absl::Time budget_end) : stop_(stop), budget_end_(budget_end) {}

  // True once the budget has run out or `stop` says stop; sticky. Reads the
  // clock on every call, so callers in tight loops poll it every few steps.
  bool ShouldStop() {
    if (reason_ != Reason::kNone) return true;
    if (stop_.ShouldStop()) {
      reason_ = Reason::kStopCondition;
    } else if (absl::Now() >= budget_end_) {
      reason_ = Reason::kBudget;
    }
    return reason_ != Reason::kNone;
  }

  Reason reason() const { return reason_; }

 private:
  const StopCondition& stop_;
  absl::Time budget_end_;
  Reason reason_ = Reason::kNone;
};

}  // namespace predrecon::planner::internal
