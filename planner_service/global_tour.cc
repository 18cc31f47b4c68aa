#include "planner_service/global_tour.h"

#include <chrono>
#include <algorithm>
#include <cmath>
#include <limits>

#include "planner_service/internal/parallel_for.h"

namespace predrecon::planner {

absl::Status GlobalTourOptions::Validate() const {
  if (!(beta1 >= 0) || !(beta2 >= 0)) return absl::InvalidArgumentError("beta1, beta2: must be >= 0");
  if (!(v_max_mps > 0)) return absl::InvalidArgumentError("v_max_mps: must be > 0");
  if (!(yaw_rate_radps > 0)) return absl::InvalidArgumentError("yaw_rate_radps: must be > 0");
  if (!(unreachable_cost_s > 0)) return absl::InvalidArgumentError("unreachable_cost_s: must be > 0");
  if (threads < 1) return absl::InvalidArgumentError("threads: must be >= 1");
  if (path_search_expansions < 0) return absl::InvalidArgumentError("path_search_expansions: must be >= 0");
  return atsp.Validate();
}

double MotionCost(double path_length_m, double yaw_a_rad, double yaw_b_rad, const GlobalTourOptions& options) {
  return path_length_m / options.v_max_mps + YawDistance(yaw_a_rad, yaw_b_rad) / options.yaw_rate_radps;
}

double ConsistencyCost(const Eigen::Vector3d& current_m, const Eigen::Vector3d& viewpoint_m,
                       const Eigen::Vector3d& last_direction) {
  const Eigen::Vector3d d = viewpoint_m - current_m;
  if (last_direction.squaredNorm() < 1e-12 || d.squaredNorm() < 1e-12) return 0.0;
  return std::acos(std::clamp(d.normalized().dot(last_direction.normalized()), -1.0, 1.0));
}

absl::StatusOr<GlobalTour> PlanGlobalTour(const Pose4& current, const Eigen::Vector3d& last_direction,
                                          const std::vector<Pose4>& viewpoints, const PathFinder& paths,
                                          const GlobalTourOptions& options, const StopCondition& stop) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const auto t0 = std::chrono::steady_clock::now();
  GlobalTour tour;
  const int n = static_cast<int>(viewpoints.size()) + 1;
  std::vector<Pose4> nodes = {current};
  nodes.insert(nodes.end(), viewpoints.begin(), viewpoints.end());
  // Path lengths are symmetric: one query per pair. First the straight
  // segments (-1: blocked).
  Eigen::MatrixXd length = Eigen::MatrixXd::Zero(n, n);
  // Rows on `threads` threads; each pair is written by its row's thread only.
  internal::ParallelFor(n, options.threads, [&](int i) {
    for (int j = i + 1; j < n; ++j) {
      const Eigen::Vector3d &a = nodes[i].position_m, &b = nodes[j].position_m;
      length(i, j) = length(j, i) = paths.SegmentFree(a, b) ? (b - a).norm() : -1.0;
    }
  });
  // Chains of free segments through other nodes for the blocked pairs.
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Eigen::MatrixXd chained = length.unaryExpr([](double l) { return l < 0 ? kInf : l; });
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i) {
      if (chained(i, k) == kInf) continue;
      for (int j = 0; j < n; ++j) chained(i, j) = std::min(chained(i, j), chained(i, k) + chained(k, j));
    }
  // A* for the pairs no chain joins, in row order while the budget lasts: a
  // search runs when the ones before it expanded fewer cells than the
  // budget. With `chain_found_paths`, each path found joins the chains, and
  // a pair a chain joins by the time its turn comes is not searched (except
  // the drone's, below): around a large building A* from one side rarely
  // reaches a view it could reach through another node, and those searches
  // spent the whole budget. The searches are independent, so they run
  // `threads` at a time and are then taken in order; a result whose pair a
  // chain joined meanwhile, or that comes after the budget ran out, is
  // dropped: the same pairs are searched, with the same lengths, as one at a
  // time. A search is not launched beside one whose path would join its pair.
  std::vector<std::pair<int, int>> searches;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (length(i, j) < 0 && chained(i, j) == kInf) searches.emplace_back(i, j);
  // A path of length l between i and j, into the chains.
  const auto add_to_chains = [&](int i, int j, double l) {
    for (int a = 0; a < n; ++a) {
      const double via_i = chained(a, i), via_j = chained(a, j);
      if (via_i == kInf && via_j == kInf) continue;
      for (int b = 0; b < n; ++b) {
        const double c = std::min(via_i + l + chained(j, b), via_j + l + chained(i, b));
        if (c < chained(a, b)) chained(a, b) = c;
      }
    }
  };
  // The drone's own pairs (row 0) are always searched and join only the
  // chains of free segments: the first leg is flown to the next view
  // directly, so a view the drone reaches only through another one must not
  // look near to it.
  const Eigen::RowVectorXd drone_chains = chained.row(0);
  const auto joined = [&](std::size_t q) {
    return options.chain_found_paths && searches[q].first != 0 && chained(searches[q].first, searches[q].second) < kInf;
  };
  // Whether a path found for one of the searches `before` would join the
  // pair of search q into the chains as they are (add_to_chains): each of
  // its ends already chained to an end of that search's pair.
  const auto may_join = [&](std::size_t q, const std::vector<std::size_t>& before) {
    if (!options.chain_found_paths || searches[q].first == 0) return false;
    const auto [p, r] = searches[q];
    for (std::size_t l : before) {
      const auto [i, j] = searches[l];
      if ((chained(p, i) < kInf || chained(p, j) < kInf) && (chained(r, i) < kInf || chained(r, j) < kInf)) return true;
    }
    return false;
  };
  int64_t expansions = 0;
  const int batch = std::max(1, options.threads);
  std::vector<PathResult> found(static_cast<std::size_t>(batch));
  // Each slot of a batch keeps what its searches learnt of their start's
  // grid (astar.h): the next search of the same row in that slot reuses it.
  std::vector<PathSearchCache> caches(static_cast<std::size_t>(batch));
  std::vector<std::size_t> launched;
  std::size_t next = 0;
  while (next < searches.size() && expansions < options.path_search_expansions) {
    if (absl::Status s = stop.Check("global tour"); !s.ok()) return s;
    launched.clear();
    for (std::size_t q = next; q < searches.size() && static_cast<int>(launched.size()) < batch; ++q) {
      if (joined(q)) continue;
      // A pair that a path found by a search launched before it would join
      // waits for the next batch: run beside it, its search was thrown away
      // (five palace plans spent 45-90 ms on such a search, beside the
      // drone's own of 900-3 400 expansions).
      if (!launched.empty() && may_join(q, launched)) break;
      launched.push_back(q);
    }
    internal::ParallelFor(static_cast<int>(launched.size()), batch, [&](int k) {
      const auto [i, j] = searches[launched[k]];
      found[k] = paths.FindPath(nodes[i].position_m, nodes[j].position_m, stop, &caches[k]);
    });
    const std::size_t end = launched.empty() ? searches.size() : launched.back() + 1;
    int used = 0;
    for (std::size_t k = 0; next < end && expansions < options.path_search_expansions; ++next) {
      const auto [i, j] = searches[next];
      const PathResult* r = k < launched.size() && launched[k] == next ? &found[k++] : nullptr;
      if (joined(next)) continue;  // the chain's length, below
      ++used;
      ++tour.path_queries;
      expansions += r->expansions;
      if (r->found()) {
        length(i, j) = length(j, i) = r->length_m;
        if (options.chain_found_paths) add_to_chains(i, j, r->length_m);
      }
    }
    tour.path_searches_dropped += static_cast<int>(launched.size()) - used;
  }
  // The pairs without a segment or a path of their own: joined by a chain
  // (the shortest, of free segments and paths found), or unreachable (cost
  // unreachable_cost_s): their search failed, or the budget ran out first.
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      if (length(i, j) >= 0) continue;
      if (const double chain = i == 0 ? drone_chains(j) : chained(i, j); chain < kInf) {
        length(i, j) = length(j, i) = chain;
        ++tour.chained_pairs;
      } else {
        ++tour.unreachable_pairs;
      }
    }
  tour.costs = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < n; ++k) {
    for (int h = 1; h < n; ++h) {  // column 0 stays 0: the open path ends anywhere
      if (k == h) continue;
      const double cg = length(k, h) < 0 ? options.unreachable_cost_s
                                         : MotionCost(length(k, h), nodes[k].yaw_rad, nodes[h].yaw_rad, options);
      if (k == 0) {
        const double gc = options.consistency_cost
                              ? ConsistencyCost(current.position_m, nodes[h].position_m, last_direction)
                              : 0.0;
        tour.costs(k, h) = options.beta1 * cg + options.beta2 * gc;
      } else {
        tour.costs(k, h) = cg;
      }
    }
  }
  const auto t1 = std::chrono::steady_clock::now();
  tour.cost_matrix_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  AtspOptions atsp = options.atsp;
  atsp.form = AtspForm::kOpenPath;
  auto solved = SolveAtsp(tour.costs, atsp, stop);
  if (!solved.ok()) return solved.status();
  tour.atsp = solved->summary;
  for (int node : solved->order) {
    if (node != 0) tour.order.push_back(node - 1);
  }
  tour.atsp_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
  return tour;
}

}  // namespace predrecon::planner
