// Instance generators for the ATSP solver's tests and benchmark: random
// asymmetric matrices of several kinds, and "planner-like" matrices shaped as
// the planner's global-tour costs (Section V-B of the paper). Deterministic
// for a seed. Thread-safe (no shared state).
#pragma once

#include <cstdint>

#include "Eigen/Core"

namespace predrecon::planner::internal {

enum class RandomCostKind {
  kUniform,        // i.i.d. uniform in [0, 100): asymmetric, triangle violations everywhere
  kFewValues,      // integers in {0..4}: very many equal costs
  kMetricPlusSkew, // Euclidean plane distances + a small asymmetric term
};

// An n x n matrix with zeros on the diagonal.
Eigen::MatrixXd RandomCostMatrix(int n, RandomCostKind kind, uint64_t seed);

// Viewpoints at random 3-D positions p_i (a 60 x 60 x 20 m box) and yaws
// psi_i; cost(i, j) = |p_i - p_j| / 0.85 + |psi_i - psi_j| / 0.5 (wrapped to
// [0, pi]) + u_ij with u_ij uniform in [0, 0.5) (asymmetric), in seconds.
// Row 0 (the drone) adds 5 * the angle between p_j - p_0 and a fixed last
// flight direction (the paper's consistency term); column 0 is 0 (returning
// to the drone is free), so the open path from 0 is the planner's tour.
Eigen::MatrixXd PlannerLikeCostMatrix(int n, uint64_t seed);

}  // namespace predrecon::planner::internal
