// Local search moves for the asymmetric TSP (see local_search.h).
#include "planner_service/tsp/internal/local_search.h"

#include <algorithm>
#include <cassert>

namespace predrecon::planner::internal {

LocalSearch::LocalSearch(const CostMatrix& c, const NeighbourLists& nb, LocalSearchMoves moves, double epsilon)
    : c_(c),
      nb_(nb),
      moves_(moves),
      epsilon_(epsilon),
      n_(c.size()),
      pos_(n_),
      skew_(n_),
      queue_(n_),
      queued_(n_, 0),
      two_opt_pending_(n_, 0) {
  tour_.reserve(n_);
  buffer_.reserve(n_);
}

void LocalSearch::SetTour(const std::vector<int>& tour) {
  assert(static_cast<int>(tour.size()) == n_);
  tour_ = tour;
  RebuildIndex();
  std::fill(queued_.begin(), queued_.end(), 0);
  std::fill(two_opt_pending_.begin(), two_opt_pending_.end(), 0);
  two_opt_list_.clear();
  queue_head_ = queue_size_ = 0;
}

void LocalSearch::Activate(int v) {
  if (queued_[v]) return;
  queued_[v] = 1;
  int tail = queue_head_ + queue_size_;
  if (tail >= n_) tail -= n_;
  queue_[tail] = v;
  ++queue_size_;
}

void LocalSearch::ActivateAll() {
  for (int v : tour_) Activate(v);
}

double LocalSearch::ReversalSaving(int u, int v) {
  if (skew_valid_below_ < n_) {
    for (int i = std::max(1, skew_valid_below_); i < n_; ++i) {
      skew_[i] = skew_[i - 1] + c_(tour_[i - 1], tour_[i]) - c_(tour_[i], tour_[i - 1]);
    }
    skew_valid_below_ = n_;
  }
  const int pu = pos_[u], pv = pos_[v];
  if (pu <= pv) return skew_[pv] - skew_[pu];
  return skew_[n_ - 1] - skew_[pu] + c_(tour_[n_ - 1], tour_[0]) - c_(tour_[0], tour_[n_ - 1]) + skew_[pv];
}

void LocalSearch::RebuildIndex() {
  cost_ = 0.0;
  for (int i = 0; i < n_; ++i) {
    pos_[tour_[i]] = i;
    cost_ += c_(tour_[i], tour_[i + 1 == n_ ? 0 : i + 1]);
  }
  skew_[0] = 0.0;
  skew_valid_below_ = 1;
}

void LocalSearch::Reconnect(std::initializer_list<Segment> segments, double gain) {
  const Segment* segs = segments.begin();
  const int count = static_cast<int>(segments.size());
  auto length = [&](const Segment& s) {
    const int d = pos_[s.last] - pos_[s.first];
    return d >= 0 ? d + 1 : d + 1 + n_;
  };
  // Keep the longest forward segment in place; rewrite the others after it.
  int fixed = -1, fixed_length = 0;
  for (int i = 0; i < count; ++i) {
    if (segs[i].reversed) continue;
    const int len = length(segs[i]);
    if (len > fixed_length) {
      fixed = i;
      fixed_length = len;
    }
  }
  int start = 0;
  buffer_.clear();
  if (fixed >= 0) start = pos_[segs[fixed].last] + 1 == n_ ? 0 : pos_[segs[fixed].last] + 1;
  for (int j = 1; j <= count; ++j) {
    const Segment& s = segs[(fixed + j + count) % count];
    if (fixed >= 0 && &s == &segs[fixed]) break;
    if (!s.reversed) {
      for (int i = pos_[s.first];; i = (i + 1 == n_ ? 0 : i + 1)) {
        buffer_.push_back(tour_[i]);
        if (tour_[i] == s.last) break;
      }
    } else {
      for (int i = pos_[s.last];; i = (i == 0 ? n_ - 1 : i - 1)) {
        buffer_.push_back(tour_[i]);
        if (tour_[i] == s.first) break;
      }
    }
  }
  assert(static_cast<int>(buffer_.size()) + std::max(fixed_length, 0) == n_);
  const int m = static_cast<int>(buffer_.size());
  int i = start;
  for (int j = 0; j < m; ++j) {
    tour_[i] = buffer_[j];
    pos_[buffer_[j]] = i;
    i = i + 1 == n_ ? 0 : i + 1;
  }
  // Arcs into positions start .. start+m (mod n) changed.
  const int first_changed = (start + m > n_ || start == 0) ? 0 : start;
  skew_valid_below_ = std::min(skew_valid_below_, std::max(1, first_changed));
  cost_ -= gain;
  ++moves_applied_;
}

bool LocalSearch::TrySegmentSwap(int a) {
  // Removes (a,t2), (t4,x), (c,d); adds (a,x), (t4,d), (c,t2):
  //   a [t2..t4] [x..c] d  ->  a [x..c] [t2..t4] d.
  const int k = nb_.k;
  const int t2 = Next(a);
  const double out_a = c_(a, t2);
  const int* succ_a = nb_.Successors(a);
  const double* succ_a_cost = nb_.SuccessorCosts(a);
  for (int r = 0; r < k; ++r) {
    const int x = succ_a[r];
    const double g1 = out_a - succ_a_cost[r];
    if (g1 < 0.0) break;  // sorted by c(a, x)
    if (x == t2) continue;
    const int t4 = Prev(x);
    const int prev_a = Prev(a);
    const int next_x = Next(x);
    const double g2 = g1 + c_(t4, x);
    // d among t4's cheapest successors, with d in [next(x) .. a].
    const int* succ_t4 = nb_.Successors(t4);
    const double* succ_t4_cost = nb_.SuccessorCosts(t4);
    for (int q = 0; q < k; ++q) {
      const int d = succ_t4[q];
      const double g3 = g2 - succ_t4_cost[q];
      if (g3 < 0.0) break;
      if (!Between(next_x, d, a)) continue;
      const int cc = Prev(d);
      const double gain = g3 + c_(cc, d) - c_(cc, t2);
      if (gain > epsilon_) {
        Reconnect({{d, a, false}, {x, cc, false}, {t2, t4, false}}, gain);
        for (int v : {a, t2, t4, x, cc, d}) Activate(v);
        return true;
      }
    }
    // c among t2's cheapest predecessors, with c in [x .. prev(a)].
    const int* pred_t2 = nb_.Predecessors(t2);
    const double* pred_t2_cost = nb_.PredecessorCosts(t2);
    for (int q = 0; q < k; ++q) {
      const int cc = pred_t2[q];
      const double g3 = g2 - pred_t2_cost[q];
      if (g3 < 0.0) break;
      if (cc == a || !Between(x, cc, prev_a)) continue;
      const int d = Next(cc);
      const double gain = g3 + c_(cc, d) - c_(t4, d);
      if (gain > epsilon_) {
        Reconnect({{d, a, false}, {x, cc, false}, {t2, t4, false}}, gain);
        for (int v : {a, t2, t4, x, cc, d}) Activate(v);
        return true;
      }
    }
  }
  return false;
}

bool LocalSearch::TryOrOpt(int a) {
  const int k = nb_.k;
  // Segments of 1..3 nodes starting at a, and of 2..3 nodes ending at a.
  for (int variant = 0; variant < 5; ++variant) {
    const int len = variant < 3 ? variant + 1 : variant - 1;
    if (n_ - len < 2) continue;
    int s = a, e = a;
    if (variant < 3) {
      for (int i = 1; i < len; ++i) e = Next(e);
    } else {
      for (int i = 1; i < len; ++i) s = Prev(s);
    }
    const int p = Prev(s), q = Next(e);
    const double removal = c_(p, s) + c_(e, q) - c_(p, q);
    // Internal arcs of the segment, forwards and backwards (len <= 3).
    double inner_fwd = 0.0, inner_bwd = 0.0;
    for (int v = s; v != e; v = Next(v)) {
      inner_fwd += c_(v, Next(v));
      inner_bwd += c_(Next(v), v);
    }
    const double flip = inner_fwd - inner_bwd;  // reversing the segment's own arcs
    if (removal < 0.0 && (len == 1 || removal + flip < 0.0)) continue;
    auto outside = [&](int v) { return !Between(s, v, e); };
    auto apply = [&](int u, int v, bool reversed, double gain) {
      // [q..u] S [v..p]
      Reconnect({{q, u, false}, {s, e, reversed}, {v, p, false}}, gain);
      for (int w : {p, q, s, e, u, v}) Activate(w);
    };
    // Each loop walks a cost-sorted candidate list and stops once the partial
    // gain (removal minus the new arc it tries) is no longer positive.
    if (removal >= 0.0) {
      // Kept orientation: u -> s ... e -> v.
      const int* pred_s = nb_.Predecessors(s);
      const double* pred_s_cost = nb_.PredecessorCosts(s);
      for (int r = 0; r < k; ++r) {
        const int u = pred_s[r];
        const double partial = removal - pred_s_cost[r];
        if (partial < 0.0) break;
        if (u == p || !outside(u)) continue;
        const int v = Next(u);
        if (const double gain = partial + c_(u, v) - c_(e, v); gain > epsilon_) {
          apply(u, v, false, gain);
          return true;
        }
      }
      const int* succ_e = nb_.Successors(e);
      const double* succ_e_cost = nb_.SuccessorCosts(e);
      for (int r = 0; r < k; ++r) {
        const int v = succ_e[r];
        const double partial = removal - succ_e_cost[r];
        if (partial < 0.0) break;
        if (v == q || !outside(v)) continue;
        const int u = Prev(v);
        if (const double gain = partial + c_(u, v) - c_(u, s); gain > epsilon_) {
          apply(u, v, false, gain);
          return true;
        }
      }
    }
    if (len == 1 || removal + flip < 0.0) continue;
    // Reversed: u -> e ... s -> v.
    const int* pred_e = nb_.Predecessors(e);
    const double* pred_e_cost = nb_.PredecessorCosts(e);
    for (int r = 0; r < k; ++r) {
      const int u = pred_e[r];
      const double partial = removal + flip - pred_e_cost[r];
      if (partial < 0.0) break;
      if (u == p || !outside(u)) continue;
      const int v = Next(u);
      if (const double gain = partial + c_(u, v) - c_(s, v); gain > epsilon_) {
        apply(u, v, true, gain);
        return true;
      }
    }
    const int* succ_s = nb_.Successors(s);
    const double* succ_s_cost = nb_.SuccessorCosts(s);
    for (int r = 0; r < k; ++r) {
      const int v = succ_s[r];
      const double partial = removal + flip - succ_s_cost[r];
      if (partial < 0.0) break;
      if (v == q || !outside(v)) continue;
      const int u = Prev(v);
      if (const double gain = partial + c_(u, v) - c_(u, e); gain > epsilon_) {
        apply(u, v, true, gain);
        return true;
      }
    }
  }
  return false;
}

bool LocalSearch::TryTwoOpt(int a) {
  const int k = nb_.k;
  // New arc a -> t4: reverses [t2..t4], then t2 -> x.
  {
    const int t2 = Next(a);
    const double out_a = c_(a, t2);
    const int* succ_a = nb_.Successors(a);
    const double* succ_a_cost = nb_.SuccessorCosts(a);
    for (int r = 0; r < k; ++r) {
      const int t4 = succ_a[r];
      // Sorted by c(a, t4). A move whose new arc a -> t4 is no cheaper than
      // a -> t2 is looked for from x instead (the second form, y = t2).
      const double g1 = out_a - succ_a_cost[r];
      if (g1 < 0.0) break;
      if (t4 == t2) continue;
      const int x = Next(t4);
      const double gain = g1 + c_(t4, x) - c_(t2, x) + ReversalSaving(t2, t4);
      if (gain > epsilon_) {
        Reconnect({{x, a, false}, {t2, t4, true}}, gain);
        for (int v : {a, t2, t4, x}) Activate(v);
        return true;
      }
    }
  }
  // New arc y -> a: reverses [y..p] (p = prev(a)), then w -> p.
  {
    const int p = Prev(a);
    const double in_a = c_(p, a);
    const int* pred_a = nb_.Predecessors(a);
    const double* pred_a_cost = nb_.PredecessorCosts(a);
    for (int r = 0; r < k; ++r) {
      const int y = pred_a[r];
      const double g1 = in_a - pred_a_cost[r];
      if (g1 < 0.0) break;
      if (y == p) continue;
      const int w = Prev(y);
      const double gain = g1 + c_(w, y) - c_(w, p) + ReversalSaving(y, p);
      if (gain > epsilon_) {
        Reconnect({{a, w, false}, {y, p, true}}, gain);
        for (int v : {a, p, y, w}) Activate(v);
        return true;
      }
    }
  }
  return false;
}

bool LocalSearch::Descend(StopPoller* poller) {
  // Two phases: segment swaps and Or-opt on the queue of active nodes; once
  // it is empty, 2-opt on the nodes that phase looked at. 2-opt needs the
  // reversal prefix sums, which every move invalidates; evaluating it after
  // the cheaper moves have settled recomputes them once per round instead of
  // once per move.
  int polls = 0;
  while (true) {
    while (queue_size_ > 0) {
      if ((++polls & 15) == 0 && poller->ShouldStop()) return false;
      const int a = queue_[queue_head_];
      queue_head_ = queue_head_ + 1 == n_ ? 0 : queue_head_ + 1;
      --queue_size_;
      queued_[a] = 0;
      if (moves_.two_opt && !two_opt_pending_[a]) {
        two_opt_pending_[a] = 1;
        two_opt_list_.push_back(a);
      }
      if (moves_.segment_swap && TrySegmentSwap(a)) continue;
      if (moves_.or_opt && TryOrOpt(a)) continue;
      // An improved node was re-activated by the move itself.
    }
    bool improved = false;
    while (!two_opt_list_.empty() && !improved) {
      if ((++polls & 15) == 0 && poller->ShouldStop()) return false;
      const int a = two_opt_list_.back();
      two_opt_list_.pop_back();
      two_opt_pending_[a] = 0;
      improved = TryTwoOpt(a);
    }
    if (!improved) return true;
  }
}

void LocalSearch::SwapSegments(int i, int l1, int l2, bool reverse) {
  assert(l1 >= 1 && l2 >= 1 && l1 + l2 <= n_ - 1);
  auto at = [&](int offset) { return tour_[(i + offset) % n_]; };
  const int a = at(0), t2 = at(1), t4 = at(l1), x = at(l1 + 1), cc = at(l1 + l2), d = at(l1 + l2 + 1);
  // a [t2..t4] [x..cc] d  ->  a [x..cc] [t2..t4] d, or a [x..cc] [t4..t2] d.
  const double removed = c_(a, t2) + c_(t4, x) + c_(cc, d);
  double gain = removed - c_(a, x) - c_(t4, d) - c_(cc, t2);
  if (reverse) gain = removed - c_(a, x) - c_(cc, t4) - c_(t2, d) + ReversalSaving(t2, t4);
  Reconnect({{d, a, false}, {x, cc, false}, {t2, t4, reverse}}, gain);
  for (int v : {a, t2, t4, x, cc, d}) Activate(v);
}

}  // namespace predrecon::planner::internal
