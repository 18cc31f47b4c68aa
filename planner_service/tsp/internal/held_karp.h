// Held–Karp dynamic programming for the ATSP: the exact reference for small
// instances. Private to planner_service/tsp; the public face is
// SolveAtspExact in atsp.h.
#pragma once

#include <optional>
#include <vector>

#include "planner_service/tsp/internal/cost_matrix.h"
#include "planner_service/tsp/internal/stop_poller.h"

namespace predrecon::planner::internal {

// The largest instance HeldKarp accepts: O(2^n n) memory (~18 MB at 18
// nodes) and O(2^n n^2) time (~40 ms at 18 nodes).
inline constexpr int kMaxHeldKarpNodes = 18;

// An optimal closed tour on `c`, starting at node 0 (ties: the first found in
// a fixed order, so the answer is deterministic). 1 <= c.size() <=
// kMaxHeldKarpNodes. Returns nullopt when `poller` says stop first.
std::optional<std::vector<int>> HeldKarp(const CostMatrix& c, StopPoller* poller);

}  // namespace predrecon::planner::internal
