#include "planner_service/trajectory/internal/lbfgs.h"

#include <algorithm>
#include <cmath>

namespace predrecon::planner::internal {

LbfgsSummary MinimizeLbfgs(LbfgsCost cost, Eigen::VectorXd* x, const LbfgsOptions& options,
                           absl::FunctionRef<bool()> should_stop) {
  LbfgsSummary summary;
  const Eigen::Index n = x->size();
  const int m = std::max(1, options.memory);
  Eigen::VectorXd g(n), g_new(n), x_new(n), d(n), s_tmp(n), y_tmp(n);
  Eigen::MatrixXd s_mem(n, m), y_mem(n, m);
  Eigen::VectorXd rho(m), alpha(m);
  int stored = 0, newest = -1;  // ring buffer of correction pairs

  double f = cost(*x, &g);
  ++summary.evaluations;
  summary.initial_cost = summary.final_cost = f;
  if (!std::isfinite(f)) {
    summary.termination = LbfgsTermination::kNonFinite;
    return summary;
  }
  if (n == 0) {
    summary.termination = LbfgsTermination::kGradient;
    return summary;
  }
  int small_decreases = 0;
  while (true) {
    if (g.lpNorm<Eigen::Infinity>() <= options.gradient_tolerance * std::max(1.0, std::abs(f))) {
      summary.termination = LbfgsTermination::kGradient;
      break;
    }
    if (summary.iterations >= options.max_iterations) {
      summary.termination = LbfgsTermination::kIterations;
      break;
    }
    if (should_stop()) {
      summary.termination = LbfgsTermination::kStopped;
      break;
    }
    // Direction: two-loop recursion, H0 = gamma I.
    d = -g;
    for (int k = 0; k < stored; ++k) {
      const int i = (newest - k + m) % m;
      alpha[i] = rho[i] * s_mem.col(i).dot(d);
      d -= alpha[i] * y_mem.col(i);
    }
    double step = 1.0;
    if (stored > 0) {
      d *= s_mem.col(newest).dot(y_mem.col(newest)) / y_mem.col(newest).squaredNorm();
      for (int k = stored - 1; k >= 0; --k) {
        const int i = (newest - k + m) % m;
        const double beta = rho[i] * y_mem.col(i).dot(d);
        d += (alpha[i] - beta) * s_mem.col(i);
      }
    } else {
      step = options.first_step / g.norm();
    }
    double slope = g.dot(d);
    if (!(slope < 0)) {  // not a descent direction: restart from steepest descent
      stored = 0;
      d = -g;
      step = options.first_step / g.norm();
      slope = g.dot(d);
    }
    // Backtracking on the Armijo condition.
    bool accepted = false;
    double f_new = f;
    for (int ls = 0; ls < options.max_line_search_steps; ++ls) {
      x_new = *x + step * d;
      f_new = cost(x_new, &g_new);
      ++summary.evaluations;
      if (std::isfinite(f_new) && f_new <= f + options.armijo * step * slope) {
        accepted = true;
        break;
      }
      // Minimiser of the quadratic through f, slope and f_new, kept in [0.1, 0.5] of the step.
      double next = 0.5 * step;
      if (std::isfinite(f_new)) {
        const double denom = 2.0 * (f_new - f - slope * step);
        if (denom > 0) next = std::clamp(-slope * step * step / denom, 0.1 * step, 0.5 * step);
      } else {
        next = 0.1 * step;
      }
      step = next;
    }
    ++summary.iterations;
    if (!accepted) {
      if (stored > 0) {  // retry from steepest descent before giving up
        stored = 0;
        continue;
      }
      summary.termination = LbfgsTermination::kLineSearchFailed;
      break;
    }
    // Correction pair (kept only with enough curvature).
    s_tmp = x_new - *x;
    y_tmp = g_new - g;
    const double sy = s_tmp.dot(y_tmp);
    if (sy > 0 && sy > 1e-12 * s_tmp.norm() * y_tmp.norm()) {
      newest = (newest + 1) % m;
      s_mem.col(newest) = s_tmp;
      y_mem.col(newest) = y_tmp;
      rho[newest] = 1.0 / sy;
      stored = std::min(stored + 1, m);
    }
    const double decrease = f - f_new;
    x->swap(x_new);
    g.swap(g_new);
    f = f_new;
    summary.final_cost = f;
    small_decreases = decrease <= options.cost_tolerance * std::max(std::abs(f), 1e-12) ? small_decreases + 1 : 0;
    if (small_decreases >= 2) {
      summary.termination = LbfgsTermination::kCost;
      break;
    }
  }
  summary.final_cost = f;
  return summary;
}

}  // namespace predrecon::planner::internal
