// Candidate lists and start tours for the ATSP heuristic (see construction.h).
#include "planner_service/tsp/internal/construction.h"

#include <algorithm>
#include <numeric>
#include <tuple>

namespace predrecon::planner::internal {
namespace {

// The k cheapest of `nodes` by `cost(node)`, ties by index, sorted.
template <typename CostFn>
void KCheapest(int n, int self, int k, CostFn cost, int* out, std::vector<int>* scratch) {
  scratch->clear();
  for (int j = 0; j < n; ++j) {
    if (j != self) scratch->push_back(j);
  }
  auto less = [&](int a, int b) {
    const double ca = cost(a), cb = cost(b);
    return ca < cb || (ca == cb && a < b);
  };
  std::partial_sort(scratch->begin(), scratch->begin() + k, scratch->end(), less);
  std::copy(scratch->begin(), scratch->begin() + k, out);
}

int Find(std::vector<int>& parent, int v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

}  // namespace

NeighbourLists BuildNeighbourLists(const CostMatrix& c, int k) {
  const int n = c.size();
  NeighbourLists nb;
  nb.k = std::max(0, std::min(k, n - 1));
  nb.succ.resize(static_cast<size_t>(n) * nb.k);
  nb.pred.resize(static_cast<size_t>(n) * nb.k);
  if (nb.k == 0) return nb;
  std::vector<int> scratch;
  scratch.reserve(n);
  for (int i = 0; i < n; ++i) {
    KCheapest(n, i, nb.k, [&](int j) { return c(i, j); }, nb.succ.data() + static_cast<size_t>(i) * nb.k,
              &scratch);
    KCheapest(n, i, nb.k, [&](int j) { return c(j, i); }, nb.pred.data() + static_cast<size_t>(i) * nb.k,
              &scratch);
  }
  nb.succ_cost.resize(nb.succ.size());
  nb.pred_cost.resize(nb.pred.size());
  for (int i = 0; i < n; ++i) {
    for (int r = 0; r < nb.k; ++r) {
      const size_t at = static_cast<size_t>(i) * nb.k + r;
      nb.succ_cost[at] = c(i, nb.succ[at]);
      nb.pred_cost[at] = c(nb.pred[at], i);
    }
  }
  return nb;
}

std::vector<int> GreedyTour(const CostMatrix& c, const NeighbourLists& nb) {
  const int n = c.size();
  if (n <= 1) return std::vector<int>(n, 0);
  struct Arc {
    double cost;
    int from, to;
  };
  std::vector<Arc> arcs;
  arcs.reserve(static_cast<size_t>(n) * nb.k * 2);
  for (int i = 0; i < n; ++i) {
    for (int r = 0; r < nb.k; ++r) {
      const int j = nb.Successors(i)[r];
      arcs.push_back({c(i, j), i, j});
      const int h = nb.Predecessors(i)[r];
      arcs.push_back({c(h, i), h, i});
    }
  }
  std::sort(arcs.begin(), arcs.end(), [](const Arc& a, const Arc& b) {
    return std::tie(a.cost, a.from, a.to) < std::tie(b.cost, b.from, b.to);
  });
  std::vector<int> next(n, -1), prev(n, -1), parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  int joined = 0;
  for (const Arc& a : arcs) {
    if (joined == n - 1) break;
    if (next[a.from] != -1 || prev[a.to] != -1) continue;
    const int ra = Find(parent, a.from), rb = Find(parent, a.to);
    if (ra == rb) continue;
    parent[ra] = rb;
    next[a.from] = a.to;
    prev[a.to] = a.from;
    ++joined;
  }
  // Chain the fragments: from the end of the current one to the cheapest
  // unvisited fragment head.
  std::vector<char> visited(n, 0);
  std::vector<int> heads;
  for (int v = 0; v < n; ++v) {
    if (prev[v] == -1) heads.push_back(v);
  }
  std::vector<int> tour;
  tour.reserve(n);
  // Start with the fragment that holds node 0 (the tour is rotated to start
  // at 0 at the end).
  int head = 0;
  while (prev[head] != -1) head = prev[head];
  while (true) {
    for (int v = head; v != -1; v = next[v]) {
      tour.push_back(v);
      visited[v] = 1;
    }
    if (static_cast<int>(tour.size()) == n) break;
    const int tail = tour.back();
    int best = -1;
    for (int h : heads) {
      if (visited[h]) continue;
      if (best == -1 || c(tail, h) < c(tail, best)) best = h;
    }
    head = best;
  }
  std::rotate(tour.begin(), std::find(tour.begin(), tour.end(), 0), tour.end());
  return tour;
}

std::vector<int> NearestNeighbourTour(const CostMatrix& c) {
  const int n = c.size();
  std::vector<int> tour;
  tour.reserve(n);
  if (n == 0) return tour;
  std::vector<char> visited(n, 0);
  int cur = 0;
  visited[0] = 1;
  tour.push_back(0);
  for (int step = 1; step < n; ++step) {
    int best = -1;
    for (int j = 0; j < n; ++j) {
      if (!visited[j] && (best == -1 || c(cur, j) < c(cur, best))) best = j;
    }
    visited[best] = 1;
    tour.push_back(best);
    cur = best;
  }
  return tour;
}

}  // namespace predrecon::planner::internal
