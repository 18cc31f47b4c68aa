// Candidate (neighbour) lists and the start tour of the ATSP heuristic.
// Private to planner_service/tsp; everything here is deterministic and keeps
// no state between calls.
#pragma once

#include <vector>

#include "planner_service/tsp/internal/cost_matrix.h"

namespace predrecon::planner::internal {

// For every node, its k cheapest successors (by c(i, .)) and its k cheapest
// predecessors (by c(., i)), each sorted by cost, ties by node index.
struct NeighbourLists {
  int k = 0;
  std::vector<int> succ;  // succ[i * k + r]: the r-th cheapest successor of i
  std::vector<int> pred;  // pred[i * k + r]: the r-th cheapest predecessor of i
  // The arc costs beside them (read in order instead of from the matrix):
  std::vector<double> succ_cost;  // c(i, succ[i * k + r])
  std::vector<double> pred_cost;  // c(pred[i * k + r], i)

  const int* Successors(int i) const { return succ.data() + static_cast<size_t>(i) * k; }
  const int* Predecessors(int i) const { return pred.data() + static_cast<size_t>(i) * k; }
  const double* SuccessorCosts(int i) const { return succ_cost.data() + static_cast<size_t>(i) * k; }
  const double* PredecessorCosts(int i) const { return pred_cost.data() + static_cast<size_t>(i) * k; }
};

// k is clamped to n - 1. O(n^2 log k).
NeighbourLists BuildNeighbourLists(const CostMatrix& c, int k);

// Greedy arc matching on the candidate arcs: arcs in order of cost are kept
// when their tail has no successor yet, their head no predecessor and they
// close no cycle; the resulting fragments are then chained by nearest
// neighbour from the fragment holding node 0. Returns a tour starting at 0.
std::vector<int> GreedyTour(const CostMatrix& c, const NeighbourLists& nb);

// Nearest neighbour from node 0 over the full matrix; O(n^2).
std::vector<int> NearestNeighbourTour(const CostMatrix& c);

}  // namespace predrecon::planner::internal
