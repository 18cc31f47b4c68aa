// Local search for the asymmetric TSP on an array tour, driven by neighbour
// lists and a queue of active nodes ("don't-look bits"). Every move keeps the
// tour valid and accounts for direction-dependent costs:
//  - segment swap (the orientation-preserving 3-opt move, "or3opt"):
//    a [t2..t4] [x..c] d  ->  a [x..c] [t2..t4] d;
//  - Or-opt: a segment of 1–3 nodes moved elsewhere, kept or reversed (a
//    reversed segment's internal arcs are charged in their new direction);
//  - 2-opt: a segment reversed, with the reversal of its internal arcs
//    charged exactly (prefix sums of each arc's forward-minus-backward cost,
//    refreshed lazily; 2-opt runs after the other moves have settled).
// A move is first-improvement on cost-sorted candidate lists with the usual
// positive-partial-gain pruning. Applying one rewrites only the tour outside
// its longest kept segment. Private to planner_service/tsp. Not thread-safe;
// one per solve.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <vector>

#include "planner_service/tsp/internal/construction.h"
#include "planner_service/tsp/internal/cost_matrix.h"
#include "planner_service/tsp/internal/stop_poller.h"

namespace predrecon::planner::internal {

struct LocalSearchMoves {
  bool segment_swap = true;
  bool or_opt = true;
  bool two_opt = true;
};

class LocalSearch {
 public:
  // `c` and `nb` are borrowed and must outlive this. A move is applied only
  // when it gains more than `epsilon` (>= 0; guards against cycling on
  // rounding noise).
  LocalSearch(const CostMatrix& c, const NeighbourLists& nb, LocalSearchMoves moves, double epsilon);

  LocalSearch(const LocalSearch&) = delete;
  LocalSearch& operator=(const LocalSearch&) = delete;

  // `tour`: a permutation of 0..n-1, n >= 4. Deactivates every node.
  void SetTour(const std::vector<int>& tour);
  const std::vector<int>& tour() const { return tour_; }
  // The closed tour's cost, kept up to date move by move; O(1).
  double Cost() const { return cost_; }

  void ActivateAll();
  // Applies improving moves until no active node has one. Returns false when
  // `poller` stopped it first (the tour is valid either way).
  bool Descend(StopPoller* poller);

  // The kick: with a = tour()[i], swaps the l1 nodes after a with the l2
  // nodes after those, and with `reverse` also reverses the l1 nodes;
  // 1 <= l1, l2 and l1 + l2 <= n - 1. Activates the endpoints of the changed
  // arcs.
  void SwapSegments(int i, int l1, int l2, bool reverse = false);

  int64_t moves_applied() const { return moves_applied_; }

 private:
  struct Segment {
    int first;  // nodes; the segment is the forward path first..last
    int last;
    bool reversed;
  };

  int Next(int v) const { return tour_[pos_[v] + 1 == n_ ? 0 : pos_[v] + 1]; }
  int Prev(int v) const { return tour_[pos_[v] == 0 ? n_ - 1 : pos_[v] - 1]; }
  // Whether b lies on the forward path from a to c (both included).
  bool Between(int a, int b, int c) const {
    const int pa = pos_[a], pb = pos_[b], pc = pos_[c];
    return pa <= pc ? (pa <= pb && pb <= pc) : (pb >= pa || pb <= pc);
  }
  // What reversing the forward path u..v saves on its own arcs: the sum of
  // c(w, next(w)) - c(next(w), w) over them.
  double ReversalSaving(int u, int v);

  bool TrySegmentSwap(int a);
  bool TryOrOpt(int a);
  bool TryTwoOpt(int a);

  // Replaces the tour by the concatenation of `segments` (which must cover
  // it, in the new cyclic order), saving `gain` on the cost. The longest
  // segment kept in its orientation stays where it is; only the others are
  // rewritten.
  void Reconnect(std::initializer_list<Segment> segments, double gain);
  // Positions and the reversal prefix sums from scratch.
  void RebuildIndex();
  void Activate(int v);

  const CostMatrix& c_;
  const NeighbourLists& nb_;
  const LocalSearchMoves moves_;
  const double epsilon_;
  const int n_;
  std::vector<int> tour_, pos_, buffer_;
  double cost_ = 0.0;
  // skew_[i]: sum over positions k < i of c(t[k], t[k+1]) - c(t[k+1], t[k]),
  // valid below skew_valid_below_ (recomputed lazily by ReversalSaving).
  std::vector<double> skew_;
  int skew_valid_below_ = 0;
  // FIFO of active nodes (a ring of capacity n; a node is in it at most once).
  std::vector<int> queue_;
  std::vector<char> queued_;
  int queue_head_ = 0, queue_size_ = 0;
  // Nodes still to try 2-opt on (see Descend).
  std::vector<int> two_opt_list_;
  std::vector<char> two_opt_pending_;
  int64_t moves_applied_ = 0;
};

}  // namespace predrecon::planner::internal
