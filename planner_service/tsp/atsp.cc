// The ATSP solver's entry points: validation, the small and exact cases, and
// the iterated local search driver (see atsp.h).
#include "planner_service/tsp/atsp.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "planner_service/tsp/internal/construction.h"
#include "planner_service/tsp/internal/cost_matrix.h"
#include "planner_service/tsp/internal/held_karp.h"
#include "planner_service/tsp/internal/local_search.h"
#include "planner_service/tsp/internal/random.h"
#include "planner_service/tsp/internal/stop_poller.h"

namespace predrecon::planner {
namespace {

using internal::CostMatrix;
using internal::StopPoller;

static_assert(kMaxExactAtspNodes == internal::kMaxHeldKarpNodes);

// How much the acceptance temperature rises over a stall (see SolveHeuristic).
constexpr double kReheat = 4.0;

// `tour` rotated so that it starts at node 0.
std::vector<int> StartAtZero(std::vector<int> tour) {
  auto it = std::find(tour.begin(), tour.end(), 0);
  std::rotate(tour.begin(), it, tour.end());
  return tour;
}

double OrderCost(const Eigen::MatrixXd& costs, const std::vector<int>& order, AtspForm form) {
  const int n = static_cast<int>(order.size());
  double sum = 0.0;
  for (int i = 0; i + 1 < n; ++i) sum += costs(order[i], order[i + 1]);
  if (form == AtspForm::kClosedTour && n >= 2) sum += costs(order[n - 1], order[0]);
  return sum;
}

// n <= 3: every order starting at 0.
AtspResult SolveTrivial(const Eigen::MatrixXd& costs, AtspForm form) {
  const int n = static_cast<int>(costs.rows());
  AtspResult result;
  for (int i = 0; i < n; ++i) result.order.push_back(i);
  if (n == 3) {
    const std::vector<int> other = {0, 2, 1};
    if (OrderCost(costs, other, form) < OrderCost(costs, result.order, form)) result.order = other;
  }
  result.summary.cost = result.summary.initial_cost = OrderCost(costs, result.order, form);
  result.summary.optimal = true;
  result.summary.termination = AtspTermination::kTrivial;
  return result;
}

// Rounding guard for move gains: a tiny fraction of the largest arc cost.
double GainEpsilon(const CostMatrix& c) {
  double max_cost = 0.0;
  for (int i = 0; i < c.size(); ++i) {
    for (int j = 0; j < c.size(); ++j) max_cost = std::max(max_cost, c(i, j));
  }
  return 1e-12 * max_cost;
}

AtspTermination FromPoller(const StopPoller& poller) {
  return poller.reason() == StopPoller::Reason::kStopCondition ? AtspTermination::kStopCondition
                                                                : AtspTermination::kTimeBudget;
}

// Greedy start tour + iterated local search.
AtspResult SolveHeuristic(const Eigen::MatrixXd& costs, const CostMatrix& c, const AtspOptions& options,
                          StopPoller* poller) {
  const int n = c.size();
  const internal::NeighbourLists nb = internal::BuildNeighbourLists(c, options.neighbours);
  std::vector<int> best = internal::GreedyTour(c, nb);
  AtspResult result;
  AtspSummary& summary = result.summary;
  summary.initial_cost = OrderCost(costs, best, options.form);

  internal::LocalSearchMoves moves;
  moves.two_opt = options.two_opt;
  internal::LocalSearch search(c, nb, moves, GainEpsilon(c));
  search.SetTour(best);
  search.ActivateAll();
  bool stopped = poller->ShouldStop() || !search.Descend(poller);
  double current_cost = search.Cost();
  double best_cost = current_cost;
  best = search.tour();

  internal::SplitMix64 rng(options.seed);
  const int max_segment = std::max(1, std::min(options.kick_max_segment, (n - 1) / 2));
  std::vector<int> saved;
  double temperature = options.acceptance_temperature * best_cost / n;
  int64_t stalled = 0;
  summary.termination = AtspTermination::kStalled;
  while (!stopped) {
    if (options.max_iterations > 0 && summary.iterations >= options.max_iterations) {
      summary.termination = AtspTermination::kIterationLimit;
      break;
    }
    if (stalled >= options.max_stalled_iterations) {
      summary.termination = AtspTermination::kStalled;
      break;
    }
    if (poller->ShouldStop()) {
      stopped = true;
      break;
    }
    saved = search.tour();
    const int i = static_cast<int>(rng.Uniform(n));
    const int l1 = 1 + static_cast<int>(rng.Uniform(max_segment));
    const int l2 = 1 + static_cast<int>(rng.Uniform(max_segment));
    // Once the search has stalled for half its limit, a quarter of the kicks
    // also reverse a segment: a reversal is what the orientation-preserving
    // moves cannot undo, so it leaves basins they keep returning to.
    const bool reverse = options.two_opt && 2 * stalled >= options.max_stalled_iterations && (rng.Next() & 3) == 0;
    search.SwapSegments(i, l1, l2, reverse);
    stopped = !search.Descend(poller);
    ++summary.iterations;
    const double cost = search.Cost();
    // Strictly better by a relative margin, so rounding noise does not count.
    const bool improved_best = cost < best_cost - 1e-12 * std::abs(best_cost);
    if (improved_best) {
      best_cost = cost;
      best = search.tour();
      ++summary.improvements;
      stalled = 0;
    } else {
      ++stalled;
    }
    // Accept better and equal tours, worse ones with a probability that
    // falls with how much worse. The temperature rises while the search
    // stalls (to 5x at max_stalled_iterations), to climb out of deep basins.
    const double worse = cost - current_cost;
    bool accept = worse <= 1e-12 * std::abs(current_cost);
    if (!accept && temperature > 0.0) {
      const double heat = 1.0 + kReheat * static_cast<double>(stalled) /
                                    static_cast<double>(options.max_stalled_iterations);
      accept = rng.UniformDouble() < std::exp(-worse / (heat * temperature));
    }
    if (accept) {
      current_cost = cost;
    } else {
      search.SetTour(saved);
    }
    if (improved_best) temperature = options.acceptance_temperature * best_cost / n;
  }
  if (stopped) {
    summary.termination = FromPoller(*poller);
    summary.cut_short = true;
  }
  summary.moves = search.moves_applied();
  result.order = StartAtZero(std::move(best));
  summary.cost = OrderCost(costs, result.order, options.form);
  return result;
}

}  // namespace

absl::Status AtspOptions::Validate() const {
  if (time_budget < absl::ZeroDuration()) {
    return absl::InvalidArgumentError(
        absl::StrCat("AtspOptions.time_budget must be >= 0, got ", absl::FormatDuration(time_budget)));
  }
  if (exact_max_nodes < 0 || exact_max_nodes > kMaxExactAtspNodes) {
    return absl::InvalidArgumentError(absl::StrCat("AtspOptions.exact_max_nodes must be in [0, ",
                                                   kMaxExactAtspNodes, "], got ", exact_max_nodes));
  }
  if (neighbours < 1) {
    return absl::InvalidArgumentError(absl::StrCat("AtspOptions.neighbours must be >= 1, got ", neighbours));
  }
  if (max_iterations < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("AtspOptions.max_iterations must be >= 0 (0: no limit), got ", max_iterations));
  }
  if (max_stalled_iterations < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("AtspOptions.max_stalled_iterations must be >= 1, got ", max_stalled_iterations));
  }
  if (!(acceptance_temperature >= 0.0) || !std::isfinite(acceptance_temperature)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "AtspOptions.acceptance_temperature must be finite and >= 0, got ", acceptance_temperature));
  }
  if (kick_max_segment < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("AtspOptions.kick_max_segment must be >= 1, got ", kick_max_segment));
  }
  return absl::OkStatus();
}

std::string AtspTerminationName(AtspTermination t) {
  switch (t) {
    case AtspTermination::kTrivial:
      return "trivial";
    case AtspTermination::kExact:
      return "exact";
    case AtspTermination::kStalled:
      return "stalled";
    case AtspTermination::kIterationLimit:
      return "iteration_limit";
    case AtspTermination::kTimeBudget:
      return "time_budget";
    case AtspTermination::kStopCondition:
      return "stop_condition";
  }
  return "unknown";
}

absl::Status ValidateAtspCosts(const Eigen::MatrixXd& costs, AtspForm form) {
  if (costs.rows() != costs.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("ATSP cost matrix must be square, got ", costs.rows(), " x ", costs.cols()));
  }
  const Eigen::Index n = costs.rows();
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      if (i == j || (form == AtspForm::kOpenPath && j == 0)) continue;
      const double v = costs(i, j);
      if (!std::isfinite(v)) {
        return absl::InvalidArgumentError(absl::StrCat("ATSP cost(", i, ", ", j, ") = ", v, " is not finite"));
      }
      if (v < 0.0) {
        return absl::InvalidArgumentError(absl::StrCat("ATSP cost(", i, ", ", j, ") = ", v, " is negative"));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<double> AtspOrderCost(const Eigen::MatrixXd& costs, absl::Span<const int> order, AtspForm form) {
  const int n = static_cast<int>(costs.rows());
  if (costs.rows() != costs.cols() || static_cast<int>(order.size()) != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("order has ", order.size(), " nodes for a ", costs.rows(), " x ", costs.cols(), " matrix"));
  }
  std::vector<char> seen(n, 0);
  for (int v : order) {
    if (v < 0 || v >= n || seen[v]) {
      return absl::InvalidArgumentError(absl::StrCat("order is not a permutation of 0..", n - 1, " (node ", v, ")"));
    }
    seen[v] = 1;
  }
  return OrderCost(costs, std::vector<int>(order.begin(), order.end()), form);
}

absl::StatusOr<AtspResult> SolveAtsp(const Eigen::MatrixXd& costs, const AtspOptions& options,
                                     const StopCondition& stop) {
  const absl::Time start = absl::Now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = ValidateAtspCosts(costs, options.form); !s.ok()) return s;
  const int n = static_cast<int>(costs.rows());
  AtspResult result;
  if (n <= 3) {
    result = SolveTrivial(costs, options.form);
  } else {
    StopPoller poller(stop, start + options.time_budget);
    const CostMatrix c(costs, options.form == AtspForm::kOpenPath);
    bool solved = false;
    if (n <= options.exact_max_nodes && !poller.ShouldStop()) {
      std::optional<std::vector<int>> tour = internal::HeldKarp(c, &poller);
      if (tour.has_value()) {
        result.order = std::move(*tour);
        result.summary.cost = result.summary.initial_cost = OrderCost(costs, result.order, options.form);
        result.summary.optimal = true;
        result.summary.termination = AtspTermination::kExact;
        solved = true;
      }
    }
    // Also the fallback when the exact search was stopped: the heuristic then
    // returns its start tour at once.
    if (!solved) result = SolveHeuristic(costs, c, options, &poller);
  }
  result.summary.num_nodes = n;
  result.summary.time_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  return result;
}

absl::StatusOr<AtspResult> SolveAtspExact(const Eigen::MatrixXd& costs, AtspForm form, const StopCondition& stop) {
  const absl::Time start = absl::Now();
  if (absl::Status s = ValidateAtspCosts(costs, form); !s.ok()) return s;
  const int n = static_cast<int>(costs.rows());
  if (n > kMaxExactAtspNodes) {
    return absl::InvalidArgumentError(
        absl::StrCat("SolveAtspExact takes at most ", kMaxExactAtspNodes, " nodes, got ", n));
  }
  AtspResult result;
  if (n <= 3) {
    result = SolveTrivial(costs, form);
  } else {
    if (absl::Status s = stop.Check("exact ATSP"); !s.ok()) return s;
    StopPoller poller(stop, absl::InfiniteFuture());
    const CostMatrix c(costs, form == AtspForm::kOpenPath);
    std::optional<std::vector<int>> tour = internal::HeldKarp(c, &poller);
    if (!tour.has_value()) {
      absl::Status s = stop.Check("exact ATSP");
      return s.ok() ? absl::DeadlineExceededError("exact ATSP stopped") : s;
    }
    result.order = std::move(*tour);
    result.summary.cost = result.summary.initial_cost = OrderCost(costs, result.order, form);
    result.summary.optimal = true;
    result.summary.termination = AtspTermination::kExact;
  }
  result.summary.num_nodes = n;
  result.summary.time_ms = absl::ToDoubleMilliseconds(absl::Now() - start);
  return result;
}

}  // namespace predrecon::planner
