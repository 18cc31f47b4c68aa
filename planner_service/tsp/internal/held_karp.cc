// Held–Karp dynamic programming (see held_karp.h).
#include "planner_service/tsp/internal/held_karp.h"

#include <cstdint>
#include <limits>

namespace predrecon::planner::internal {

std::optional<std::vector<int>> HeldKarp(const CostMatrix& c, StopPoller* poller) {
  const int n = c.size();
  if (n <= 2) {
    std::vector<int> tour;
    for (int i = 0; i < n; ++i) tour.push_back(i);
    return tour;
  }
  // Nodes 1..n-1 are bits 0..m-1. best[mask * m + j]: the cheapest path that
  // starts at node 0, visits exactly the nodes in `mask` and ends at node j+1.
  const int m = n - 1;
  const uint32_t full = (1u << m) - 1;
  const double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> best(static_cast<size_t>(full + 1) * m, kInf);
  std::vector<int8_t> parent(static_cast<size_t>(full + 1) * m, -1);
  for (int j = 0; j < m; ++j) best[(static_cast<size_t>(1u << j)) * m + j] = c(0, j + 1);
  for (uint32_t mask = 1; mask < full; ++mask) {
    if ((mask & 1023u) == 0 && poller->ShouldStop()) return std::nullopt;
    const double* row = &best[static_cast<size_t>(mask) * m];
    for (int j = 0; j < m; ++j) {
      if (!(mask & (1u << j)) || row[j] == kInf) continue;
      const double base = row[j];
      for (int k = 0; k < m; ++k) {
        if (mask & (1u << k)) continue;
        const size_t idx = static_cast<size_t>(mask | (1u << k)) * m + k;
        const double cand = base + c(j + 1, k + 1);
        if (cand < best[idx]) {
          best[idx] = cand;
          parent[idx] = static_cast<int8_t>(j);
        }
      }
    }
  }
  int last = 0;
  double best_cost = kInf;
  for (int j = 0; j < m; ++j) {
    const double cand = best[static_cast<size_t>(full) * m + j] + c(j + 1, 0);
    if (cand < best_cost) {
      best_cost = cand;
      last = j;
    }
  }
  std::vector<int> tour(n);
  tour[0] = 0;
  uint32_t mask = full;
  for (int i = n - 1; i >= 1; --i) {
    tour[i] = last + 1;
    const int p = parent[static_cast<size_t>(mask) * m + last];
    mask &= ~(1u << last);
    last = p;
  }
  return tour;
}

}  // namespace predrecon::planner::internal
