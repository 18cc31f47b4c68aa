// A small limited-memory BFGS minimiser (Nocedal and Wright, Numerical
// Optimization, 2nd ed., Algorithm 7.4, the two-loop recursion) with a
// backtracking line search on the Armijo condition (safeguarded quadratic
// interpolation), for the trajectory optimiser's smooth penalty costs. Pairs
// with too little curvature (s.y <= eps |s| |y|) are skipped, so the inverse
// Hessian estimate stays positive definite on non-convex costs without a
// Wolfe line search.
//
// Thread-safety: reentrant.
#pragma once

#include <Eigen/Core>

#include "absl/functional/function_ref.h"

namespace predrecon::planner::internal {

struct LbfgsOptions {
  int memory = 8;            // correction pairs kept; >= 1
  int max_iterations = 100;  // >= 1
  // Converged when |g|_inf <= gradient_tolerance * max(1, |f|) ...
  double gradient_tolerance = 1e-6;
  // ... or when the cost decreased by less than cost_tolerance * max(|f|, 1e-12)
  // twice in a row.
  double cost_tolerance = 1e-6;
  double armijo = 1e-4;  // sufficient decrease constant c1
  int max_line_search_steps = 20;
  // Length of the first step (steepest descent), in units of x: the first
  // trial point is x - first_step * g / |g|.
  double first_step = 0.1;
};

enum class LbfgsTermination {
  kGradient,          // gradient small enough
  kCost,              // no more progress in cost
  kIterations,        // max_iterations
  kLineSearchFailed,  // no step along steepest descent decreased the cost
  kStopped,           // should_stop() returned true
  kNonFinite,         // the cost at the start was not finite
};

struct LbfgsSummary {
  LbfgsTermination termination = LbfgsTermination::kIterations;
  int iterations = 0;
  int evaluations = 0;
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

// The cost at x; writes the gradient (already sized like x).
using LbfgsCost = absl::FunctionRef<double(const Eigen::VectorXd& x, Eigen::VectorXd* gradient)>;

// Minimises `cost` from *x; *x ends at the best point found. `should_stop` is
// polled once per iteration.
LbfgsSummary MinimizeLbfgs(LbfgsCost cost, Eigen::VectorXd* x, const LbfgsOptions& options,
                           absl::FunctionRef<bool()> should_stop);

}  // namespace predrecon::planner::internal
