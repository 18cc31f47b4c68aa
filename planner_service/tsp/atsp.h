// The planner's asymmetric travelling salesman solver: the global tour over
// the viewpoint clusters (the paper's global planning stage, Section V). Node 0 is the drone's
// current position; the paper's cost matrix charges nothing for returning to
// it, so the tour it wants is an open path from node 0 (AtspForm::kOpenPath),
// which is the same as a closed tour on that matrix. Both forms are offered.
//
// SolveAtsp: Held–Karp dynamic programming up to a few nodes (exact), else a
// greedy start tour improved by iterated local search: a local search of
// segment swaps (the orientation-preserving 3-opt move), Or-opt and 2-opt
// with reversed arcs charged in their new direction, on neighbour lists;
// kicked by random segment swaps (the double bridge; once stalled, some with
// a reversed segment); worse tours accepted now and then, as in simulated
// annealing; until a time budget, an iteration or no-improvement limit, or
// the caller's StopCondition. Deterministic for a given input, options and seed
// as long as the time budget and the StopCondition do not cut the search.
//
// Thread-safety: every function here is reentrant (no global state); any
// number of threads may solve at once.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "core/stop_condition.h"

namespace predrecon::planner {

enum class AtspForm {
  // A closed tour 0 -> ... -> 0; its cost includes the arc back to 0.
  kClosedTour,
  // A path from node 0 through every other node, ending anywhere; column 0
  // of the matrix (arcs back to the start) is neither read nor checked.
  kOpenPath,
};

// The largest instance SolveAtspExact accepts (its memory is O(2^n n)).
inline constexpr int kMaxExactAtspNodes = 18;

struct AtspOptions {
  AtspForm form = AtspForm::kClosedTour;
  // Wall-clock budget of one call, from its start; >= 0 (InfiniteDuration():
  // none, the default, so the answer does not depend on load). When it runs
  // out the best tour so far comes back, marked cut short. Benchmarks set one
  // (the TSPLIB benchmark uses 100 ms); the planner bounds the search by
  // max_iterations and max_stalled_iterations.
  absl::Duration time_budget = absl::InfiniteDuration();
  // Seeds the kicks and the acceptance draws of the iterated local search.
  uint64_t seed = 1;
  // Instances with n <= exact_max_nodes are solved exactly by Held–Karp;
  // 0 <= exact_max_nodes <= kMaxExactAtspNodes. (n <= 3 is always exact.)
  int exact_max_nodes = 12;
  // Candidate successors and predecessors per node for the local search; >= 1.
  int neighbours = 10;
  // Iterated local search: at most this many kicks (0: no limit) ...
  int64_t max_iterations = 4000;
  // ... and stop after this many kicks in a row that did not improve the
  // best tour; >= 1. During such a stall the acceptance temperature rises
  // (to 5x) and, in its second half, a quarter of the kicks reverse a segment.
  int64_t max_stalled_iterations = 1000;
  // The kick swaps two adjacent tour segments of 1..kick_max_segment nodes
  // each (clamped to (n - 1) / 2); >= 1.
  int kick_max_segment = 50;
  // Acceptance of a kicked-and-repaired tour: better or equal always; worse
  // by d with probability exp(-d / T), T = acceptance_temperature * (best
  // tour cost / n), i.e. relative to a mean arc; >= 0 (0: never worse).
  double acceptance_temperature = 0.5;
  // Also use reversals: 2-opt moves (the reversed arcs charged in their new
  // direction) and reversing kicks. Off, the search keeps every segment's
  // orientation; a little faster on strongly asymmetric matrices, where
  // reversals rarely pay, but worse on near-symmetric ones.
  bool two_opt = true;

  // INVALID_ARGUMENT naming the first bad field.
  absl::Status Validate() const;
};

// Why the search ended.
enum class AtspTermination {
  kTrivial,              // n <= 3: enumerated
  kExact,                // Held–Karp finished
  kStalled,              // no improvement for long enough (max_stalled_iterations)
  kIterationLimit,       // max_iterations kicks
  kTimeBudget,           // options.time_budget ran out (cut short)
  kStopCondition,        // the caller's StopCondition fired (cut short)
};

std::string AtspTerminationName(AtspTermination t);

struct AtspSummary {
  int num_nodes = 0;
  // Cost of the returned order under the requested form (units of the matrix).
  double cost = 0.0;
  // Cost of the start tour, before local search (equal to `cost` when exact).
  double initial_cost = 0.0;
  // True when the order is proven optimal (Held–Karp or n <= 3).
  bool optimal = false;
  // True when the time budget or the StopCondition ended the search before
  // its own limits; the order is valid but may be improvable.
  bool cut_short = false;
  AtspTermination termination = AtspTermination::kTrivial;
  int64_t iterations = 0;        // kicks of the iterated local search
  int64_t improvements = 0;      // kicks that improved the best tour
  int64_t moves = 0;             // local search moves applied, kicks included
  double time_ms = 0.0;          // wall-clock time of the call
};

struct AtspResult {
  // A permutation of 0..n-1 with order[0] == 0 (empty for n == 0).
  std::vector<int> order;
  AtspSummary summary;
};

// OK when `costs` is square, and every entry off the diagonal is finite and
// >= 0 (for kOpenPath, column 0 is not checked); else INVALID_ARGUMENT
// naming the first bad entry as cost(row, col). The diagonal is ignored.
absl::Status ValidateAtspCosts(const Eigen::MatrixXd& costs, AtspForm form);

// Cost of `order` (a permutation of 0..n-1) under `form`; the arc back to
// order[0] is counted for kClosedTour only. INVALID_ARGUMENT when `order` is
// not a permutation of the matrix's nodes.
absl::StatusOr<double> AtspOrderCost(const Eigen::MatrixXd& costs, absl::Span<const int> order, AtspForm form);

// Solves the ATSP given by `costs` (row = from, column = to; any units, e.g.
// seconds of flight). Errors: INVALID_ARGUMENT for bad options or costs (see
// ValidateAtspCosts). Running out of time is not an error: the best tour found
// comes back with summary.cut_short (a valid tour even when `stop` had already
// fired on entry: then the greedy start tour). `stop` and the budget are
// polled every few microseconds of search. Above exact_max_nodes the result
// is heuristic (no optimality guarantee). Time O(n^2) to set up (neighbour
// lists), then bounded by the options; memory O(n^2).
absl::StatusOr<AtspResult> SolveAtsp(const Eigen::MatrixXd& costs, const AtspOptions& options,
                                     const StopCondition& stop = StopCondition());

// The exact optimum by Held–Karp dynamic programming (the reference for the
// heuristic): O(2^n n^2) time, O(2^n n) memory. Errors: INVALID_ARGUMENT for
// bad costs or n > kMaxExactAtspNodes; CANCELLED / DEADLINE_EXCEEDED when
// `stop` fires first (there is no partial answer).
absl::StatusOr<AtspResult> SolveAtspExact(const Eigen::MatrixXd& costs, AtspForm form,
                                          const StopCondition& stop = StopCondition());

}  // namespace predrecon::planner
