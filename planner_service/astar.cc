#include "planner_service/astar.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <queue>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"

namespace predrecon::planner {

absl::Status PathOptions::Validate() const {
  if (!(clearance_m >= 0) || !std::isfinite(clearance_m)) {
    return absl::InvalidArgumentError("clearance_m: must be finite and >= 0");
  }
  if (grid_step_vox < 1 || grid_step_vox > 16) return absl::InvalidArgumentError("grid_step_vox: must be in [1, 16]");
  if (!(time_budget_ms > 0)) return absl::InvalidArgumentError("time_budget_ms: must be > 0");
  if (max_expansions < 1) return absl::InvalidArgumentError("max_expansions: must be >= 1");
  if (!(known_free_radius_m >= 0) || !std::isfinite(known_free_radius_m) || !known_free_center_m.allFinite()) {
    return absl::InvalidArgumentError("known_free_radius_m: must be finite and >= 0, known_free_center_m finite");
  }
  return absl::OkStatus();
}

bool BlindMoves::IsBlind(const Eigen::Vector3d& d) const {
  const double run = d.head<2>().norm();
  if (d.z() > 0) return d.z() > max_rise_tan * run;
  if (d.z() < 0) return -d.z() > max_drop_tan * run;
  return false;
}

namespace {
constexpr double kBlindFovMargin_rad = 3.0 * M_PI / 180;  // this near the field of view's edge counts as blind
constexpr double kBlindProbe_m = 0.6;                      // structure is probed this far beside the point
}  // namespace

BlindMoves BlindMovesOfCamera(double pitch_rad, double vfov_rad, double ground_m, const VoxelMap* map,
                              const Esdf* esdf) {
  BlindMoves blind;
  const double top = pitch_rad + 0.5 * vfov_rad - kBlindFovMargin_rad;
  const double bottom = pitch_rad - 0.5 * vfov_rad + kBlindFovMargin_rad;
  constexpr double kSteepest = 0.5 * M_PI - 1e-6;
  blind.max_rise_tan = top > 0 ? std::tan(std::min(top, kSteepest)) : 0.0;
  blind.max_drop_tan = bottom < 0 ? std::tan(std::min(-bottom, kSteepest)) : 0.0;
  const double reach = esdf->max_distance_m() - 0.5 * map->resolution();
  // Down the column in steps a little under the ESDF's reach, so the probes'
  // balls overlap; the lowest stays a metre clear of the ground.
  const double step = std::max(0.2, 0.9 * reach);
  const double lowest = ground_m + 1.0 + reach;
  blind.near_structure = [map, esdf, reach, step, lowest](const Eigen::Vector3d& p) {
    static const Eigen::Vector3d kProbes[] = {
        {0, 0, 0}, {kBlindProbe_m, 0, 0}, {-kBlindProbe_m, 0, 0}, {0, kBlindProbe_m, 0}, {0, -kBlindProbe_m, 0}};
    for (double z = p.z();; z -= step) {
      for (const Eigen::Vector3d& o : kProbes) {
        const Eigen::Vector3i v = map->VoxelIndex(Eigen::Vector3d(p.x() + o.x(), p.y() + o.y(), z));
        if (map->InMap(v) && esdf->VoxelDistance(v) < reach) return true;
      }
      if (!(z - step >= lowest)) return false;  // (a NaN ends it too)
    }
  };
  return blind;
}

const char* PathStatusName(PathStatus status) {
  switch (status) {
    case PathStatus::kStraight: return "straight";
    case PathStatus::kFound: return "found";
    case PathStatus::kNoPath: return "no path";
    case PathStatus::kOutOfBudget: return "out of budget";
    case PathStatus::kStartBlocked: return "start blocked";
    case PathStatus::kGoalBlocked: return "goal blocked";
  }
  return "?";
}

PathFinder::PathFinder(const VoxelMap* map, const Esdf* esdf, PathOptions options)
    : map_(map), esdf_(esdf), options_(options) {}

bool PathFinder::Traversable(const Eigen::Vector3d& p_m) const {
  const Eigen::Vector3i v = map_->VoxelIndex(p_m);
  if (!map_->InMap(v)) return false;
  const VoxelState s = map_->State(v);
  if (s == VoxelState::kOccupied) return false;
  if (s == VoxelState::kUnknown && (!options_.unknown_is_free || MustBeKnown(p_m))) return false;
  if (options_.forbidden && options_.forbidden(p_m)) return false;
  return options_.clearance_m <= 0 || esdf_->VoxelDistance(v) >= options_.clearance_m;
}

bool PathFinder::Traversable(const Eigen::Vector3d& p_m, const Eigen::Vector3d& direction_m) const {
  if (!Traversable(p_m)) return false;
  return !(options_.blind.enabled() && options_.blind.IsBlind(direction_m) && BlindUnknown(p_m));
}

bool PathFinder::BlindUnknown(const Eigen::Vector3d& p_m) const {
  if (!options_.blind.enabled()) return false;
  const Eigen::Vector3i v = map_->VoxelIndex(p_m);
  if (!map_->InMap(v) || map_->State(v) != VoxelState::kUnknown) return false;
  // Where the drone is now may not have been seen (as the known-free ball's
  // exemption, with or without the ball): it must be able to move off.
  if ((p_m - options_.known_free_center_m).norm() <= kKnownFreeExempt_m) return false;
  return options_.blind.near_structure(p_m);
}

bool PathFinder::MustBeKnown(const Eigen::Vector3d& p_m) const {
  if (options_.known_free_radius_m <= 0) return false;
  const double d = (p_m - options_.known_free_center_m).norm();
  return d <= options_.known_free_radius_m && d > kKnownFreeExempt_m;
}

bool PathFinder::SegmentFree(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m) const {
  return SegmentFree(a_m, b_m, b_m - a_m);
}

bool PathFinder::SegmentFree(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m,
                             const Eigen::Vector3d& direction_m) const {
  return SegmentFreeFrom(a_m, b_m, direction_m, false);
}

bool PathFinder::SegmentFreeFrom(const Eigen::Vector3d& a_m, const Eigen::Vector3d& b_m,
                                 const Eigen::Vector3d& direction_m, bool a_traversable) const {
  const double len = (b_m - a_m).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(len / (0.5 * map_->resolution()))));
  const bool blind = options_.blind.enabled() && options_.blind.IsBlind(direction_m);
  // Traversable depends on the voxel only: each voxel the samples visit is checked once in a row.
  Eigen::Vector3i last(std::numeric_limits<int>::min(), 0, 0);
  for (int i = 0; i <= steps; ++i) {
    const Eigen::Vector3d p = a_m + (b_m - a_m) * (static_cast<double>(i) / steps);
    const Eigen::Vector3i v = map_->VoxelIndex(p);
    if (v == last) continue;
    // (Sample 0 is a_m exactly: a + (b - a) * 0.)
    if (!((i == 0 && a_traversable) || Traversable(p)) || (blind && BlindUnknown(p))) return false;
    last = v;
  }
  return true;
}

PathResult PathFinder::FindPath(const Eigen::Vector3d& start_m, const Eigen::Vector3d& goal_m,
                                const StopCondition& stop, PathSearchCache* cache) const {
  PathResult result;
  result.length_m = std::numeric_limits<double>::infinity();
  if (!Traversable(start_m)) {
    result.status = PathStatus::kStartBlocked;
    return result;
  }
  if (!Traversable(goal_m)) {
    result.status = PathStatus::kGoalBlocked;
    return result;
  }
  if (SegmentFree(start_m, goal_m)) {
    result.status = PathStatus::kStraight;
    result.waypoints_m = {start_m, goal_m};
    result.length_m = (goal_m - start_m).norm();
    return result;
  }

  // A* on a grid of `step` voxels anchored at the start.
  const double step = options_.grid_step_vox * map_->resolution();
  auto to_point = [&](const Eigen::Vector3i& g) { return start_m + g.cast<double>() * step; };
  const Eigen::Vector3i goal_cell = ((goal_m - start_m) / step).array().round().cast<int>();
  struct Key {
    int64_t operator()(const Eigen::Vector3i& g) const {
      return (int64_t{g.x() + 32768} << 32) | (int64_t{g.y() + 32768} << 16) | int64_t{g.z() + 32768};
    }
  } key;
  // Per cell: the search's state, and what Traversable and BlindUnknown say
  // (both depend on the cell's point only; a cell is a neighbour of up to 26
  // expanded ones): bit 0 known, bit 1 traversable, bit 2 blind-unknown
  // known, bit 3 blind-unknown. A cell that fails them stays at g = inf.
  struct Node {
    double g = 0;
    int64_t parent = -1;
    bool closed = false;
    uint8_t checks = 0;
    Eigen::Vector3i cell;
  };
  absl::flat_hash_map<int64_t, Node> nodes;
  using Entry = std::pair<double, int64_t>;  // f, key
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  const Eigen::Vector3i origin(0, 0, 0);
  nodes[key(origin)] = Node{0.0, -1, false, 0, origin};
  open.push({(goal_m - start_m).norm(), key(origin)});
  const auto t0 = std::chrono::steady_clock::now();
  const bool timed = std::isfinite(options_.time_budget_ms);
  const auto budget = std::chrono::duration<double, std::milli>(timed ? options_.time_budget_ms : 0.0);
  static const std::vector<Eigen::Vector3i> kNeighbours = [] {
    std::vector<Eigen::Vector3i> n;
    for (int z = -1; z <= 1; ++z)
      for (int y = -1; y <= 1; ++y)
        for (int x = -1; x <= 1; ++x)
          if (x || y || z) n.emplace_back(x, y, z);
    return n;
  }();
  static const std::vector<double> kNeighbourLength = [] {  // |d| of each, in cells
    std::vector<double> l;
    for (const Eigen::Vector3i& d : kNeighbours) l.push_back(d.cast<double>().norm());
    return l;
  }();

  const auto cell_ok = [&](uint8_t& c, const Eigen::Vector3d& np, const Eigen::Vector3i& d) {
    if (!(c & 1)) c |= 1 | (Traversable(np) ? 2 : 0);
    if (!(c & 2)) return false;
    if (!options_.blind.enabled() || !options_.blind.IsBlind(d.cast<double>())) return true;
    if (!(c & 4)) c |= 4 | (BlindUnknown(np) ? 8 : 0);
    return !(c & 8);
  };

  // The moves known from earlier searches on this grid (the same start and finder).
  PathSearchCache local;
  PathSearchCache& known = cache != nullptr ? *cache : local;
  if (known.finder_ != this || !(known.start_m_ == start_m)) {
    known.moves_.clear();
    known.finder_ = this;
    known.start_m_ = start_m;
  }

  int64_t reached = -1;
  while (!open.empty()) {
    const auto [f, k] = open.top();
    open.pop();
    Node& node = nodes[k];
    if (node.closed) continue;
    node.closed = true;
    ++result.expansions;
    const Eigen::Vector3d p = to_point(node.cell);
    // The goal is reached when it is within a cell and in sight.
    if ((node.cell - goal_cell).cwiseAbs().maxCoeff() <= 1 && SegmentFree(p, goal_m)) {
      reached = k;
      break;
    }
    if ((result.expansions & 255) == 0 &&
        ((timed && std::chrono::steady_clock::now() - t0 > budget) || stop.ShouldStop())) {
      result.status = PathStatus::kOutOfBudget;
      return result;
    }
    if (result.expansions >= options_.max_expansions) {
      result.status = PathStatus::kOutOfBudget;
      return result;
    }
    const double g = node.g;
    const Eigen::Vector3i cell = node.cell;
    uint64_t& moves = known.moves_[k];  // (no other cell is added to known.moves_ in the loop)
    for (std::size_t n = 0; n < kNeighbours.size(); ++n) {
      const Eigen::Vector3i& d = kNeighbours[n];
      const Eigen::Vector3i nc = cell + d;
      const double ng = g + kNeighbourLength[n] * step;
      const int64_t nk = key(nc);
      // A closed cell, or one reached as cheaply before, gains nothing: its
      // checks (which cannot change the outcome) are skipped.
      auto [it, added] = nodes.try_emplace(nk, Node{std::numeric_limits<double>::infinity(), -1, false, 0, nc});
      if (!added && (it->second.closed || ng >= it->second.g)) continue;
      const Eigen::Vector3d np = to_point(nc);
      const uint64_t known_bit = uint64_t{1} << n, open_bit = uint64_t{1} << (32 + n);
      if (!(moves & known_bit)) {
        // Diagonal moves must not cut a blocked corner: check the segment at
        // full resolution when the step is coarse (from p, which is
        // traversable: the start was checked, every other cell before it was
        // queued).
        const bool ok = cell_ok(it->second.checks, np, d) &&
                        (options_.grid_step_vox <= 1 || SegmentFreeFrom(p, np, np - p, true));
        moves |= known_bit | (ok ? open_bit : 0);
      }
      if (!(moves & open_bit)) continue;
      it->second.g = ng;
      it->second.parent = k;
      open.push({ng + (goal_m - np).norm(), nk});
    }
  }
  if (reached < 0) {
    result.status = PathStatus::kNoPath;
    return result;
  }
  std::vector<Eigen::Vector3d> raw = {goal_m};
  for (int64_t k = reached; k >= 0; k = nodes[k].parent) raw.push_back(to_point(nodes[k].cell));
  raw.back() = start_m;  // the origin cell is the start itself
  std::reverse(raw.begin(), raw.end());
  // String pulling: keep a waypoint only where the straight line to a later one is blocked.
  std::vector<Eigen::Vector3d> pulled = {raw.front()};
  std::size_t i = 0;
  while (i + 1 < raw.size()) {
    std::size_t j = raw.size() - 1;
    while (j > i + 1 && !SegmentFree(raw[i], raw[j])) --j;
    pulled.push_back(raw[j]);
    i = j;
  }
  result.status = PathStatus::kFound;
  result.waypoints_m = std::move(pulled);
  result.length_m = 0;
  for (std::size_t w = 1; w < result.waypoints_m.size(); ++w) {
    result.length_m += (result.waypoints_m[w] - result.waypoints_m[w - 1]).norm();
  }
  return result;
}

}  // namespace predrecon::planner
