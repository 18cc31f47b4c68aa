#include "planner_service/hierarchical_planner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/camera.h"
#include "core/esdf.h"
#include "core/proto_convert.h"
#include "core/voxel_map.h"
#include "planner_service/astar.h"
#include "planner_service/clustering.h"
#include "planner_service/drone_cache.h"
#include "planner_service/global_tour.h"
#include "planner_service/internal/parallel_for.h"
#include "planner_service/internal_space.h"
#include "planner_service/local_planner.h"
#include "planner_service/offline_planner.h"
#include "planner_service/trajectory/optimizer.h"
#include "planner_service/uncovered.h"
#include "planner_service/viewpoints.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;
using ::predrecon::ToProto;  // beside planner::ToProto (offline_planner.h)

// Share of the safety margin a trajectory must keep to be accepted.
constexpr double kValidationShareOfMargin = 0.6;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// Frontier voxels (free, next to unknown) as "surface" to explore, with the
// normal pointing into the unknown; one per 4^3-voxel cell, so the frontier
// of a whole frustum stays a few thousand points. With `structure`, only the
// frontier within `reach_m` of what the map has seen occupied, at least
// `min_above_ground_m` up: where the building may go on unseen (below a roof
// edge, round a corner), not the open sky.
std::vector<UncoveredPoint> Frontier(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied,
                                     double ground_m, const Esdf* structure = nullptr, double reach_m = 0.0,
                                     double min_above_ground_m = 0.3) {
  std::vector<UncoveredPoint> out;
  // The 4^3-voxel cells that have their frontier point already.
  const Eigen::Vector3i cells = (map.dims_vox().array() + 3) / 4;
  std::vector<uint8_t> taken(static_cast<std::size_t>(cells.cast<int64_t>().prod()), 0);
  const auto cell_key = [&cells](const Eigen::Vector3i& v) {
    return (int64_t{v.z() / 4} * cells.y() + v.y() / 4) * cells.x() + v.x() / 4;
  };
  VoxelMap::StateReader state(map);
  // The highest occupied voxel of every column (above the ground), -1 where
  // none: unknown under it is inside the building, behind a roof the rays
  // missed a voxel of.
  const int64_t columns = int64_t{map.dims_vox().x()} * map.dims_vox().y();
  std::vector<int> roof;
  const auto column = [&map](const Eigen::Vector3i& v) { return int64_t{v.x()} * map.dims_vox().y() + v.y(); };
  const auto roof_above = [&](const Eigen::Vector3i& u) {  // no roof over u
    const int64_t c = column(u);
    return c < 0 || c >= columns || roof[c] < u.z();
  };
  // With `structure`, only blocks within reach of an occupied voxel can hold
  // such frontier (most of a map's free space is open air): a mask over the
  // block grid, the occupied voxels' blocks dilated by the reach (a block
  // r + 1 blocks away is at least r block widths, >= reach_m, from it).
  const int bs = map.block_size();
  const Eigen::Vector3i blocks = (map.dims_vox().array() + bs - 1) / bs;
  std::vector<uint8_t> near_structure;
  const auto block_key = [&blocks](const Eigen::Vector3i& b) {
    return (int64_t{b.z()} * blocks.y() + b.y()) * blocks.x() + b.x();
  };
  if (structure != nullptr) {
    roof.assign(static_cast<std::size_t>(columns), -1);
    near_structure.assign(static_cast<std::size_t>(blocks.prod()), 0);
    std::vector<Eigen::Vector3i> occupied_blocks;
    for (const Eigen::Vector3i& v : occupied) {
      if (map.VoxelCenter(v).z() >= ground_m + 0.5) roof[column(v)] = std::max(roof[column(v)], v.z());
      const Eigen::Vector3i b = v / bs;
      uint8_t& seen = near_structure[block_key(b)];
      if (seen == 0) occupied_blocks.push_back(b);
      seen = 1;
    }
    const int r = static_cast<int>(std::ceil(reach_m / (bs * map.resolution())));
    for (const Eigen::Vector3i& b : occupied_blocks)
      for (int z = std::max(0, b.z() - r); z <= std::min(blocks.z() - 1, b.z() + r); ++z)
        for (int y = std::max(0, b.y() - r); y <= std::min(blocks.y() - 1, b.y() + r); ++y)
          for (int x = std::max(0, b.x() - r); x <= std::min(blocks.x() - 1, b.x() + r); ++x)
            near_structure[block_key(Eigen::Vector3i(x, y, z))] = 1;
  }
  const int min_z = map.VoxelIndex(Eigen::Vector3d(0, 0, ground_m + min_above_ground_m)).z();
  map.ForEachFrontierVoxel([&](const Eigen::Vector3i& v, const Eigen::Vector3i& into_unknown_steps) {
    if (v.z() < min_z) return;
    uint8_t& cell_taken = taken[cell_key(v)];
    if (cell_taken != 0) return;
    // (The ESDF answers its max_distance_m for anything farther.)
    if (structure != nullptr) {
      const double clearance = structure->VoxelDistance(v);
      if (!(clearance < reach_m && clearance < structure->max_distance_m())) return;
    }
    const Eigen::Vector3f into_unknown = into_unknown_steps.cast<float>();
    const Eigen::Vector3f p = map.VoxelCenter(v).cast<float>();
    if (p.z() < ground_m + min_above_ground_m) return;
    if (structure != nullptr) {
      // The unknown must go on for a metre, outside the building: a hole the
      // rays missed between seen voxels, or the inside under a roof, is no
      // unseen part of its outside.
      const Eigen::Vector3f d = into_unknown.normalized();
      const int steps = std::max(1, static_cast<int>(std::lround(1.0 / map.resolution())));
      int unknown = 0;
      for (int k = 1; k <= steps; ++k) {
        const Eigen::Vector3i u = (v.cast<float>() + d * static_cast<float>(k)).array().round().cast<int>();
        if (map.InMap(u) && state(u) != VoxelState::kUnknown) continue;
        unknown += roof_above(u);
      }
      if (5 * unknown < 4 * steps) return;
    }
    cell_taken = 1;
    out.push_back({p, into_unknown.normalized(), false, true});
  }, [&](const Eigen::Vector3i& b) {
    return (b.z() + 1) * bs > min_z && (near_structure.empty() || near_structure[block_key(b)] != 0);
  });
  return out;
}

// The points of M_P the map does not contradict: not in a voxel it has seen
// free. S_I is built from these: a prediction that reaches past the real
// walls (a blurred shell, or a building predicted larger than it is) would
// otherwise fill the free space in front of them, where the views of those
// walls must be.
std::vector<Eigen::Vector3f> NotSeenFree(const PointCloud3f& cloud, const VoxelMap& map, int64_t* dropped) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(cloud.size());
  for (const Eigen::Vector3f& p : cloud.points_m) {
    if (map.State(map.VoxelIndex(p.cast<double>())) == VoxelState::kFree) continue;
    out.push_back(p);
  }
  *dropped = static_cast<int64_t>(cloud.size() - out.size());
  return out;
}

// The points of `cloud` for whose index `keep` holds, with their normals and
// confidences (each only when there is one per point: PointCloud3f's
// invariant; a cloud that breaks it keeps its points, never reads past them).
template <typename Keep>
PointCloud3f KeepPoints(const PointCloud3f& cloud, Keep keep, int64_t* dropped) {
  PointCloud3f out;
  const bool normals = cloud.has_normals() && cloud.normals.size() == cloud.size();
  const bool confidence = cloud.has_confidence() && cloud.confidence.size() == cloud.size();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!keep(i)) continue;
    out.points_m.push_back(cloud.points_m[i]);
    if (normals) out.normals.push_back(cloud.normals[i]);
    if (confidence) out.confidence.push_back(cloud.confidence[i]);
  }
  *dropped = static_cast<int64_t>(cloud.size() - out.size());
  return out;
}

// The points of `cloud` (with their normals and confidences) inside the map's grid. The map
// is the whole world the planner knows: a predicted point outside it could
// never be seen as covered, and a far-away one would stretch every grid sized
// by the prediction's extent (a single point at x = -4.6e11 m crashed the
// server; validation now also bounds coordinates by kWorldLimit_m).
PointCloud3f WithinMap(const PointCloud3f& cloud, const VoxelMap& map, int64_t* dropped) {
  const Eigen::Vector3f lo = map.origin().cast<float>();
  const Eigen::Vector3f hi = (map.origin() + map.dims_vox().cast<double>() * map.resolution()).cast<float>();
  return KeepPoints(cloud, [&](std::size_t i) {
    const Eigen::Vector3f& p = cloud.points_m[i];
    return !(p.array() < lo.array()).any() && !(p.array() >= hi.array()).any();
  }, dropped);
}

// The points of M_P at least `min_confidence` confident
// (PlannerParams.min_prediction_confidence): what a plan asks to cover. A
// cloud without confidences, or min_confidence 0, is kept whole (`cloud`
// itself is returned); otherwise the kept points go to *storage.
const PointCloud3f& Confident(const PointCloud3f& cloud, double min_confidence, PointCloud3f* storage,
                              int64_t* dropped) {
  *dropped = 0;
  if (min_confidence <= 0.0 || cloud.confidence.size() != cloud.size()) return cloud;
  *storage = KeepPoints(cloud, [&](std::size_t i) { return cloud.confidence[i] >= min_confidence; }, dropped);
  return *storage;
}

// Look where you fly: where a leg of the local path crosses unknown space
// (which a trajectory may cross beyond the known-free ball) and runs mostly
// horizontally or at least kLookMinRun_m across, the drone faces along the
// leg from kLookAhead_m before it enters the unknown until just past it, so
// the depth camera maps what the drone flies into before it gets there; the
// view's own yaw comes after. The legs' positions are kept (waypoints are
// only added on them). On palace, drones flew sideways or backwards into
// walls they had never seen (the camera faced the next view); the safety
// monitor only stops for what the map has seen. Steep legs count too when
// they cross a metre or more: on palace a 54-degree climb, 3.5 m across, flew
// sideways into a round tower the camera never faced (the climb itself is
// guarded by BlindMoves, astar.h, only next to structure the map has seen).
constexpr double kLookAhead_m = 1.5;
constexpr double kLookMinRun_m = 1.0;
std::vector<Pose4> LookWhereYouFly(const std::vector<Pose4>& path, const VoxelMap& map) {
  if (path.size() < 2) return path;
  std::vector<Pose4> out = {path.front()};
  const double step = 0.5 * map.resolution();
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const Eigen::Vector3d a = path[i].position_m, d = path[i + 1].position_m - a;
    const double length = d.norm();
    const double horizontal = d.head<2>().norm();
    double first = -1.0, last = -1.0;
    if (length > 0.3 && (horizontal >= 0.7 * length || horizontal >= kLookMinRun_m)) {
      for (double s = 0.0; s <= length; s += step) {
        const Eigen::Vector3i v = map.VoxelIndex(a + d * (s / length));
        if (!map.InMap(v) || map.State(v) == VoxelState::kUnknown) {
          if (first < 0) first = s;
          last = s;
        }
      }
    }
    if (first >= 0) {
      const double heading = std::atan2(d.y(), d.x());
      const double s0 = std::clamp(first - kLookAhead_m, 0.2 * length, length);
      const double s1 = std::min(last + 0.5, length - 0.2);
      Pose4 enter;
      enter.position_m = a + d * (s0 / length);
      enter.yaw_rad = heading;
      out.push_back(enter);
      if (s1 > s0 + 0.2) {
        Pose4 leave = enter;
        leave.position_m = a + d * (s1 / length);
        out.push_back(leave);
      }
    }
    out.push_back(path[i + 1]);
  }
  return out;
}

// Mission progress (MissionState, planner.proto): what the planner tracks
// across a drone's plans, carried by the requests.
constexpr double kReachedDistance_m = 0.6;             // the drone is at its target view ...
constexpr double kReachedYaw_rad = 20.0 * M_PI / 180;  // ... and looks its way
constexpr double kSameTarget_m = 1.0;                  // a cluster this near the last target is that target
constexpr uint32_t kViewsBeforeGivingUp = 2;           // views reached while it stayed uncovered
constexpr uint32_t kFailuresBeforeGivingUp = 3;        // plans in a row without a trajectory to it
constexpr uint32_t kPlansBeforeGivingUp = 5;           // plans in a row with the same target, still uncovered
constexpr double kCoverageTimeWithoutGain_s = 120.0;    // flight without 0.5 % more surface: COMPLETE
constexpr uint32_t kAttemptsBeforeGivingUp = 8;        // plans with the same target in all, still uncovered
constexpr int kAttemptsKept = 32;                      // recent targets whose plans are counted
constexpr int kViewsTakenKept = 64;                    // reached target views kept (MissionState.views_taken)
constexpr int kRecentCoverageKept = 64;                // coverage samples kept (MissionState.recent_coverage)
constexpr int kTargetsTried = 3;                       // tour targets tried for a trajectory per plan
constexpr double kCommittedMatch_m = 1.5;              // a committed tour target matches a cluster this near
constexpr double kTourHysteresis = 0.15;               // a new tour replaces the committed one when this much cheaper
constexpr double kKnownFreeRadius_m = 1.0;             // paths this near the drone stay in known free space
// The coverage fallback (Plan): frontier next to the mapped building.
constexpr double kStructureReach_m = 1.0;              // frontier this near occupied voxels ...
constexpr double kStructureAboveGround_m = 1.2;        // ... and this high (the ground is occupied too)
constexpr double kFrontierNeighbour_m = 0.8;           // frontier cells (one per 0.4 m) this near cluster together
constexpr int kFrontierClusterPoints = 15;             // frontier cells (0.4 m) a cluster needs to be asked for
constexpr uint32_t kFrontierViewsBeforeGivingUp = 1;   // one view reached: what it shows is mapped or never will be
constexpr uint32_t kFrontierViewsWithoutGain = 3;      // its views reached in a row that add under 1 % to the surface
constexpr double kFrontierTimeWithoutGain_s = 50.0;    // or its flight (mission time) that does
// The tail of a mission: after this much flight (mission time) without a
// coverage gain (MissionState.coverage_gain_time_s), predicted points less
// confident than PlannerParams.tail_min_prediction_confidence are not asked
// for. They are where the prediction is likely wrong; asked for, each new
// prediction moved them and they drew the drone from one side of the building
// to the other until the no-gain rule ended the mission (box_house: 160.4 m
// flown for 99.4 %, 110.4 m for 99.3 % without them). After 30 s the rule
// also fired on plateaus in mid-flight: munich_l_footprint ended at 94.2 %
// instead of 99.8 % (docs/planner.md). Those plateaus came while part of the
// surface the map had seen was still uncovered (covered / observed 0.91-0.96
// at the levels of the last gain) or the frontier next to the building still
// made many clusters (7-17); in the real tails the map's own surface was all
// but covered (0.98-1.0) and a few frontier clusters at most (0-3) were left
// beside the prediction. So with the observed surface covered to
// kCoveredShareOfObserved and at most kTailFrontierClusters frontier clusters
// in the last plan the tail starts after kUnconfidentAfterCovered_s, otherwise
// after kUnconfidentAfter_s.
constexpr double kUnconfidentAfter_s = 60.0;
constexpr double kUnconfidentAfterCovered_s = 30.0;
constexpr double kCoveredShareOfObserved = 0.98;
constexpr uint32_t kTailFrontierClusters = 3;
constexpr double kTailMinPredictionConfidence = 0.5;

// The coverage progress of MissionState (best_*, coverage_gain_time_s,
// recent_coverage) after a plan at `time_s` whose map holds `covered` and
// `observed` surface voxels: a gain is 0.5 % (and 10 voxels) more of either
// than at the last gain. The counts also fall as the map refines (grazing
// surface voxels settle free, 20 % of them on the ROS box_house mission), so
// the level at the last gain is lowered to the highest count of the last
// kCoverageFallWindow_s, never below: a fall that lasts lowers it, while a
// swing of a few per cent with where the drone is (down and back up within
// seconds) passes for no gain. (Lowered to every fall at once, the swings
// back up were gains: on palace the last 213 m of a 776 m flight. With a
// 60 s window a hip-roof building ended at 94.4 % after a real 120 s without
// new surface, where the flight went on to 99.9 %.)
constexpr double kCoverageFallWindow_s = 30.0;
void UpdateCoverageProgress(const v1::MissionState& prev, double time_s, uint32_t covered, uint32_t observed,
                            v1::MissionState* next) {
  uint32_t level_covered = prev.best_covered_voxels(), level_observed = prev.best_observed_voxels();
  next->clear_recent_coverage();
  uint32_t recent_covered = 0, recent_observed = 0;
  for (const v1::CoverageSample& s : prev.recent_coverage()) {
    if (!(s.time_s() > time_s - kCoverageFallWindow_s) || s.time_s() > time_s) continue;
    recent_covered = std::max(recent_covered, s.covered_voxels());
    recent_observed = std::max(recent_observed, s.observed_voxels());
    *next->add_recent_coverage() = s;
  }
  if (next->recent_coverage_size() > 0) {
    level_covered = std::min(level_covered, recent_covered);
    level_observed = std::min(level_observed, recent_observed);
  }
  const bool first = prev.best_covered_voxels() == 0 && prev.best_observed_voxels() == 0;
  if (first || covered >= 1.005 * level_covered + 10 || observed >= 1.005 * level_observed + 10) {
    next->set_coverage_gain_time_s(time_s);
    level_covered = covered;
    level_observed = observed;
  }
  next->set_best_covered_voxels(level_covered);
  next->set_best_observed_voxels(level_observed);
  if (next->recent_coverage_size() >= kRecentCoverageKept) next->mutable_recent_coverage()->DeleteSubrange(0, 1);
  v1::CoverageSample* sample = next->add_recent_coverage();
  sample->set_time_s(time_s);
  sample->set_covered_voxels(covered);
  sample->set_observed_voxels(observed);
}

// One more plan with the target at `centroid` (the same target as a recent
// one within kSameTarget_m); returns its plans so far.
uint32_t CountAttempt(const Eigen::Vector3d& centroid, v1::MissionState* state) {
  auto* attempts = state->mutable_attempts();
  for (v1::TargetAttempts& a : *attempts) {
    if ((FromProto(a.centroid_m()) - centroid).norm() <= kSameTarget_m) {
      a.set_plans(a.plans() + 1);
      return a.plans();
    }
  }
  if (attempts->size() >= kAttemptsKept) attempts->DeleteSubrange(0, 1);
  v1::TargetAttempts* a = attempts->Add();
  ToProto(centroid, a->mutable_centroid_m());
  a->set_plans(1);
  return 1;
}

// The drone is at `view` and looks its way.
bool Reached(const v1::Pose& view, const Pose4& pose) {
  const Pose4 v = FromProto(view);
  return (v.position_m - pose.position_m).norm() < kReachedDistance_m && YawDistance(v.yaw_rad, pose.yaw_rad) < kReachedYaw_rad;
}

// Uncovered points inside a region given up on are not asked for again;
// returns how many were left out.
int64_t DropGivenUp(const v1::MissionState& state, std::vector<UncoveredPoint>* points) {
  if (state.given_up_size() == 0) return 0;
  struct Region {
    Eigen::Vector3f centroid;
    float radius2;
    bool predicted_only;
    bool frontier_only;
  };
  std::vector<Region> regions;
  for (const v1::GivenUpRegion& r : state.given_up()) {
    regions.push_back({FromProto(r.centroid_m()).cast<float>(), static_cast<float>(r.radius_m() * r.radius_m()),
                       r.predicted_only(), r.frontier_only()});
  }
  const std::size_t before = points->size();
  points->erase(std::remove_if(points->begin(), points->end(),
                               [&regions](const UncoveredPoint& p) {
                                 for (const Region& r : regions)
                                   if ((p.predicted || !r.predicted_only) && (p.frontier || !r.frontier_only) &&
                                       (p.position_m - r.centroid).squaredNorm() <= r.radius2) {
                                     return true;
                                   }
                                 return false;
                               }),
                points->end());
  return static_cast<int64_t>(before - points->size());
}

// A cluster given up: the region its points span. A cluster mostly of
// predicted points gives up only predicted points there (a prediction inside
// a wall must not take the wall's observed surface with it).
void GiveUp(const SurfaceClusterInfo& cluster, const std::vector<UncoveredPoint>& points, v1::GiveUpReason reason,
            double time_s, v1::MissionState* state) {
  int predicted = 0, frontier = 0;
  for (uint32_t i : cluster.members) {
    predicted += points[i].predicted;
    frontier += points[i].frontier;
  }
  v1::GivenUpRegion* r = state->add_given_up();
  ToProto(cluster.centroid_m.cast<double>(), r->mutable_centroid_m());
  r->set_radius_m(std::clamp(static_cast<double>(cluster.radius_m) + 0.1, 0.3, 100.0));
  r->set_predicted_only(2 * predicted > static_cast<int>(cluster.members.size()));
  r->set_frontier_only(2 * frontier > static_cast<int>(cluster.members.size()));
  r->set_reason(reason);
  r->set_points(static_cast<uint32_t>(cluster.members.size()));
  r->set_time_s(time_s);
}

// "3 given up (1 unviewable, 2 without a viewpoint)", or "" when none.
std::string GivenUpSummary(const v1::MissionState& state) {
  if (state.given_up_size() == 0) return "";
  int counts[5] = {0, 0, 0, 0, 0};
  for (const v1::GivenUpRegion& r : state.given_up()) ++counts[std::clamp(static_cast<int>(r.reason()), 0, 4)];
  std::vector<std::string> parts;
  if (counts[v1::GIVE_UP_REASON_UNVIEWABLE]) {
    parts.push_back(absl::StrCat(counts[v1::GIVE_UP_REASON_UNVIEWABLE], " unviewable (views reached, still uncovered)"));
  }
  if (counts[v1::GIVE_UP_REASON_NO_VIEWPOINT]) {
    parts.push_back(absl::StrCat(counts[v1::GIVE_UP_REASON_NO_VIEWPOINT], " without an admissible viewpoint"));
  }
  if (counts[v1::GIVE_UP_REASON_UNREACHABLE]) {
    parts.push_back(absl::StrCat(counts[v1::GIVE_UP_REASON_UNREACHABLE], " unreachable"));
  }
  if (counts[v1::GIVE_UP_REASON_NO_PROGRESS]) {
    parts.push_back(absl::StrCat(counts[v1::GIVE_UP_REASON_NO_PROGRESS], " without progress in ",
                                 kPlansBeforeGivingUp, " plans in a row or ", kAttemptsBeforeGivingUp, " in all"));
  }
  return absl::StrCat(state.given_up_size(), " region(s) given up: ", absl::StrJoin(parts, ", "));
}

// The cluster nearest `p` within `radius`, or -1.
int NearestCluster(const std::vector<SurfaceClusterInfo>& clusters, const Eigen::Vector3d& p, double radius) {
  int best = -1;
  double best_d = radius;
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    const double d = (clusters[c].centroid_m.cast<double>() - p).norm();
    if (d <= best_d) best = static_cast<int>(c), best_d = d;
  }
  return best;
}

// The committed tour (MissionState.tour_m) carried over to this plan's
// viewpoints: its targets matched to the viewpoints' cluster centroids
// (nearest, within kCommittedMatch_m, each once), in its order; the other
// viewpoints inserted where they cost least. `costs` is the tour's matrix
// (node 0 the drone, viewpoint i node i + 1; an open path). Indices into
// the viewpoints; empty when nothing matched.
std::vector<int> CarriedOrder(const v1::MissionState& state, const std::vector<Eigen::Vector3d>& centroids,
                              const Eigen::MatrixXd& costs) {
  const int n = static_cast<int>(centroids.size());
  std::vector<char> used(n, 0);
  std::vector<int> order;
  for (const v1::Vec3& q : state.tour_m()) {
    const Eigen::Vector3d c = FromProto(q);
    int best = -1;
    double best_d = kCommittedMatch_m;
    for (int i = 0; i < n; ++i) {
      if (used[i]) continue;
      const double d = (centroids[i] - c).norm();
      if (d <= best_d) best = i, best_d = d;
    }
    if (best >= 0) {
      used[best] = 1;
      order.push_back(best);
    }
  }
  if (order.empty()) return order;
  for (int i = 0; i < n; ++i) {
    if (used[i]) continue;
    std::size_t best_k = order.size();
    double best_delta = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k <= order.size(); ++k) {
      const int a = k == 0 ? 0 : order[k - 1] + 1;
      double delta = costs(a, i + 1);
      if (k < order.size()) delta += costs(i + 1, order[k] + 1) - costs(a, order[k] + 1);
      if (delta < best_delta) best_delta = delta, best_k = k;
    }
    order.insert(order.begin() + static_cast<std::ptrdiff_t>(best_k), i);
  }
  return order;
}

// Cost of visiting the viewpoints in `order` from the drone (node 0 of `costs`).
double OpenPathCost(const Eigen::MatrixXd& costs, const std::vector<int>& order) {
  std::vector<int> nodes = {0};
  for (int i : order) nodes.push_back(i + 1);
  return AtspOrderCost(costs, nodes, AtspForm::kOpenPath).value();
}

bool Usable(const TrajectorySummary& s) {
  return s.status == TrajectoryStatus::kOk || s.status == TrajectoryStatus::kInfeasible;
}


// The set-cover views (PlannerParams.enable_set_cover_views): the uncovered
// surface points (not the frontier's) thinned to one sample per
// kCoverSampleSpacing_m cell, covered by the offline planner's greedy set
// cover over candidate view pairs (offline_planner.h: CoverSurface) with
// this plan's admissibility (clearance, bounds, S_I), sight lines (the map
// and S_I) and the views already taken. Per point, the view whose samples
// hold it (-1: none covers it, or a frontier point; kSeenByViewsTaken: views
// taken see it, and it is still uncovered).
constexpr double kCoverSampleSpacing_m = 0.5;
constexpr int kSeenByViewsTaken = -2;
// The last plan's views (MissionState.cover_views) count their gain this
// many times: the cover, and the tour, change only for a clearly better one.
constexpr double kCoverStickiness = 1.5;
constexpr std::size_t kMaxPreferredCoverViews = 256;

absl::StatusOr<std::vector<int>> CoverViews(const std::vector<UncoveredPoint>& points, const VoxelMap& map,
                                            const Esdf& esdf, const v1::MissionConfig& config,
                                            const ViewpointOptions& vp,
                                            const std::function<bool(const Eigen::Vector3d&)>& inside,
                                            const std::function<bool(const Eigen::Vector3d&)>& occluder,
                                            const v1::MissionState& prev,
                                            int threads, SurfaceCover* cover, const StopCondition& stop) {
  const double distinct_view_distance_m = map.options().distinct_view_distance_m;
  std::vector<int> sample_of(points.size(), -1);
  OfflinePlanProblem problem = ProblemFromConfig(config);
  problem.map = &map;
  problem.esdf = &esdf;
  problem.flight_bounds_m = vp.flight_bounds_m;
  problem.min_z_m = vp.min_height_m;
  problem.forbidden = inside;
  problem.occluder = occluder;
  // A view within the map's distinct-view distance (and the avoid yaw) of
  // one taken adds no view the map counts.
  problem.taken = [&vp, distinct_view_distance_m](const Pose4& v) {
    for (const Pose4& taken : vp.avoid_poses)
      if (SameView(v, taken, std::max(vp.avoid_radius_m, distinct_view_distance_m), vp.avoid_yaw_rad)) return true;
    return false;
  };
  for (const v1::CoverPair& pair : prev.cover_views()) {
    // (A plan writes one per set-cover view of its tour; more come only from
    // a client that made them up, and each costs a candidate's visibility.)
    if (problem.preferred.size() >= kMaxPreferredCoverViews) break;
    CoverView view;
    view.pair_start_m = FromProto(pair.start_m());
    view.pair_end_m = FromProto(pair.end_m());
    view.pose.position_m = 0.5 * (view.pair_start_m + view.pair_end_m);
    view.pose.yaw_rad = pair.yaw_rad();
    problem.preferred.push_back(std::move(view));
  }
  problem.preferred_weight = kCoverStickiness;
  absl::flat_hash_map<int64_t, int> cell_sample;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i].frontier) continue;
    const Eigen::Vector3i c = (points[i].position_m / kCoverSampleSpacing_m).array().floor().cast<int>();
    const int64_t cell = (int64_t{c.x()} + (1 << 20)) | ((int64_t{c.y()} + (1 << 20)) << 21) |
                         ((int64_t{c.z()} + (1 << 20)) << 42);
    auto [it, inserted] = cell_sample.try_emplace(cell, static_cast<int>(problem.surface.size()));
    if (inserted) {
      problem.surface.points_m.push_back(points[i].position_m);
      problem.surface.normals.push_back(points[i].normal);
    }
    sample_of[i] = it->second;
  }
  OfflinePlannerOptions options;
  options.clearance_m = vp.clearance_m;
  options.bounds_margin_m = 0.0;  // vp's bounds are the flight bounds already
  options.occlusion_tolerance_m = vp.occlusion_tolerance_m;
  // The map counts the pair's two views as two (uncovered.h: covered_views).
  options.min_pair_baseline_m = distinct_view_distance_m + 0.05;
  options.threads = threads;
  // Samples that kViewsBeforeGivingUp of the views already taken see (as
  // the cover's model has it) and still uncovered: the map does not count
  // views of them, so none is asked for (as a cluster is given up after as
  // many views reached). avoid_poses: the drone's pose, then the views taken.
  const std::vector<Pose4> taken(vp.avoid_poses.empty() ? vp.avoid_poses.end() : vp.avoid_poses.begin() + 1,
                                 vp.avoid_poses.end());
  std::vector<uint8_t> seen_twice = ViewsSeeing(problem, options, taken);
  problem.target.resize(seen_twice.size());
  for (std::size_t i = 0; i < seen_twice.size(); ++i) {
    seen_twice[i] = seen_twice[i] >= kViewsBeforeGivingUp;
    problem.target[i] = !seen_twice[i];
  }
  absl::StatusOr<SurfaceCover> found = CoverSurface(problem, options, stop);
  if (!found.ok()) return found.status();
  *cover = *std::move(found);
  std::vector<int> view_of_sample(problem.surface.size(), -1);
  for (std::size_t k = 0; k < cover->views.size(); ++k)
    for (int i : cover->views[k].samples) view_of_sample[i] = static_cast<int>(k);
  std::vector<int> out(points.size(), -1);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (sample_of[i] < 0) continue;
    out[i] = seen_twice[sample_of[i]] ? kSeenByViewsTaken : view_of_sample[sample_of[i]];
  }
  return out;
}

// The cluster of `members` (indices into `points`): centroid, mean normal, radius.
SurfaceClusterInfo ClusterOf(const std::vector<UncoveredPoint>& points, std::vector<uint32_t> members) {
  SurfaceClusterInfo c;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  for (uint32_t i : members) {
    c.centroid_m += points[i].position_m;
    normal += points[i].normal;
  }
  c.centroid_m /= static_cast<float>(members.size());
  c.normal = normal.norm() > 1e-6f ? Eigen::Vector3f(normal.normalized()) : Eigen::Vector3f::UnitZ();
  for (uint32_t i : members) c.radius_m = std::max(c.radius_m, (points[i].position_m - c.centroid_m).norm());
  c.members = std::move(members);
  return c;
}

// Splits a cluster into `parts` sub-clusters along its principal direction
// (the local planner's cls_1 .. cls_NL), in the order seen from `from`.
std::vector<SurfaceClusterInfo> Subdivide(const SurfaceClusterInfo& cluster, const std::vector<UncoveredPoint>& points,
                                          int parts, const Eigen::Vector3f& from) {
  Eigen::Vector3f axis = cluster.normal.cross(Eigen::Vector3f::UnitZ());
  if (axis.squaredNorm() < 1e-6f) axis = Eigen::Vector3f::UnitX();
  axis.normalize();
  if (axis.dot(cluster.centroid_m - from) < 0) axis = -axis;
  float lo = 1e30f, hi = -1e30f;
  for (uint32_t i : cluster.members) {
    const float t = axis.dot(points[i].position_m - cluster.centroid_m);
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  std::vector<SurfaceClusterInfo> subs(parts);
  for (uint32_t i : cluster.members) {
    const float t = axis.dot(points[i].position_m - cluster.centroid_m);
    const int k = std::min(parts - 1, static_cast<int>((t - lo) / std::max(1e-6f, hi - lo) * parts));
    subs[k].members.push_back(i);
  }
  std::vector<SurfaceClusterInfo> out;
  for (SurfaceClusterInfo& s : subs) {
    if (s.members.empty()) continue;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (uint32_t i : s.members) sum += points[i].position_m;
    s.centroid_m = sum / static_cast<float>(s.members.size());
    s.normal = cluster.normal;
    out.push_back(std::move(s));
  }
  return out;
}

class HierarchicalPlanner final : public Planner {
 public:
  explicit HierarchicalPlanner(const HierarchicalPlannerOptions& options) : threads_(std::max(1, options.threads)) {
    if (options.cache_drones > 0) cache_ = std::make_unique<DroneCache>(options.cache_drones);
  }

  absl::StatusOr<v1::PlanResponse> Plan(const PlanInput& in, const StopCondition& stop) override {
    // The drone's cached map, ESDF and S_I (drone_cache.h), back into the
    // cache however the plan ends.
    const bool use_cache = cache_ != nullptr && !in.drone_id.empty();
    std::unique_ptr<DroneMapState> state = use_cache ? cache_->Take(in.drone_id) : nullptr;
    if (state == nullptr) state = std::make_unique<DroneMapState>();
    struct Return {
      DroneCache* cache;
      const std::string& drone;
      std::unique_ptr<DroneMapState>& state;
      ~Return() {
        if (cache != nullptr) cache->Put(drone, std::move(state));
      }
    } give_back{use_cache ? cache_.get() : nullptr, in.drone_id, state};
    // The map and its distance field: built, or brought up to date (once:
    // both passes below plan on them).
    const auto t = Clock::now();
    EsdfOptions esdf_options;
    esdf_options.max_distance_m = std::max(1.0, in.config.safety_margin_m() + 0.5);
    MapSyncStats sync;
    // With more threads than one the ESDF's update is left for the uncovered
    // stage, where it runs beside the parts that read only the map.
    if (absl::Status s = state->Sync(in.map, in.map_crc32, esdf_options, &sync, /*defer_esdf=*/threads_ > 1);
        !s.ok()) {
      return s;
    }
    const double decode_ms = in.decode_ms;
    const double map_sync_ms = Ms(t, Clock::now());
    const v1::MapCacheOutcome cache_outcome = !use_cache                                   ? v1::MAP_CACHE_OFF
                                              : sync.kind == MapSyncStats::Kind::kReused  ? v1::MAP_CACHE_REUSED
                                              : sync.kind == MapSyncStats::Kind::kUpdated ? v1::MAP_CACHE_UPDATED
                                                                                          : v1::MAP_CACHE_MISS;
    auto with_outcome = [cache_outcome](absl::StatusOr<v1::PlanResponse> r) {
      if (r.ok()) r->mutable_timings()->set_map_cache(cache_outcome);
      return r;
    };
    if (absl::Status s = stop.Check("planning"); !s.ok()) return s;
    bool final_complete = false;  // COMPLETE for want of progress: no fallback after it
    absl::StatusOr<v1::PlanResponse> plan =
        PlanWith(in, in.state, /*frontier_pass=*/false, decode_ms, stop, *state, &final_complete);
    // Coverage mode with nothing left of M_P and the map's surface: before
    // COMPLETE, the frontier next to the mapped building. A prediction that
    // missed a wall (the back of a U, the side below a roof edge) would
    // otherwise end the mission with the wall unseen. The mission state goes
    // in as it came, with what the first pass gave up.
    const bool fallback = in.params.has_enable_frontier_fallback() ? in.params.enable_frontier_fallback() : true;
    if (plan.ok()) plan->mutable_timings()->set_map_sync_ms(map_sync_ms);
    if (!plan.ok() || plan->status() != v1::PLAN_STATUS_COMPLETE || !fallback || Explores(in) || final_complete) {
      return with_outcome(std::move(plan));
    }
    v1::MissionState prev = in.state;
    *prev.mutable_given_up() = plan->state().given_up();
    prev.set_best_covered_voxels(plan->state().best_covered_voxels());
    prev.set_best_observed_voxels(plan->state().best_observed_voxels());
    prev.set_coverage_gain_time_s(plan->state().coverage_gain_time_s());
    absl::StatusOr<v1::PlanResponse> frontier = PlanWith(in, prev, /*frontier_pass=*/true, decode_ms, stop, *state);
    if (!frontier.ok()) return frontier.status();
    frontier->mutable_timings()->set_map_sync_ms(map_sync_ms);
    if (frontier->status() == v1::PLAN_STATUS_COMPLETE) {
      frontier->set_message(absl::StrCat(plan->message(), "; ", frontier->message()));
    }
    return with_outcome(std::move(frontier));
  }

 private:
  static bool Explores(const PlanInput& in) {
    return in.mode == v1::PLAN_MODE_EXPLORATION ||
           (in.mode == v1::PLAN_MODE_UNSPECIFIED && in.predicted_surface.empty());
  }

  // One plan on the map and ESDF of `state` (synced by Plan). `prev` is the
  // mission state to go on from (the request's, or the first pass's);
  // `decode_ms` what decoding the snapshot took. The frontier pass asks only for the frontier next to
  // the mapped building (kStructureReach_m), each cluster until one view of it
  // is reached.
  absl::StatusOr<v1::PlanResponse> PlanWith(const PlanInput& in, const v1::MissionState& prev, bool frontier_pass,
                                            double decode_ms, const StopCondition& stop, DroneMapState& state,
                                            bool* final_complete = nullptr) {
    v1::PlanResponse response;
    auto* timings = response.mutable_timings();
    const v1::PlannerParams& p = in.params;
    const v1::MissionConfig& config = in.config;
    const VoxelMap* map = &state.map();
    const Esdf* esdf = &state.esdf();
    timings->set_decode_ms(decode_ms);

    // What is left to cover: M_P within the map, and the map's own surface.
    auto t = Clock::now();
    int64_t outside_map = 0;
    const PointCloud3f predicted = WithinMap(in.predicted_surface, *map, &outside_map);
    const bool explore = Explores(in);
    const bool frontier_in_coverage =
        !explore && !frontier_pass && (!p.has_enable_frontier_in_coverage() || p.enable_frontier_in_coverage());
    UncoveredOptions uncovered_options;
    uncovered_options.ground_height_m = config.ground_height_m();
    // Surfaces the capture camera sees only at grazing angles (> 60 deg off
    // their normal) are not asked for: no viewpoint could cover them.
    uncovered_options.min_normal_z = LowestViewableNormalZ(config.capture_camera().pitch_rad(),
                                                       config.capture_camera().vfov_rad(), kMaxViewIncidence_rad);
    const std::vector<Eigen::Vector3i>& occupied = state.occupied_voxels();
    // The internal space S_I of M_P (GHPR from views around it;
    // internal_space.h), needed from the clustering on. M_P already holds the
    // observed points SPM was given.
    const bool use_internal = (!p.has_enable_ghpr() || p.enable_ghpr()) && !explore && !predicted.empty();
    InternalSpaceOptions internal_options;
    internal_options.clearance_m = config.safety_margin_m();
    std::vector<Eigen::Vector3f> credible;
    int64_t seen_free = 0, unconfident = 0;
    // In the tail of a mission (kUnconfidentAfter_s without coverage gain, or
    // kUnconfidentAfterCovered_s with the observed surface covered and few
    // frontier clusters left) the predicted points the SPM is not confident
    // of are not asked for.
    double min_confidence = p.min_prediction_confidence();
    const double since_gain_s = in.time_s - prev.coverage_gain_time_s();
    const bool only_prediction_left =
        prev.best_covered_voxels() >= kCoveredShareOfObserved * prev.best_observed_voxels() &&
        prev.frontier_clusters() <= kTailFrontierClusters;
    if (prev.best_covered_voxels() > 0 &&
        since_gain_s >= (only_prediction_left ? kUnconfidentAfterCovered_s : kUnconfidentAfter_s)) {
      min_confidence = std::max(min_confidence, p.has_tail_min_prediction_confidence()
                                                    ? p.tail_min_prediction_confidence()
                                                    : kTailMinPredictionConfidence);
    }
    const InternalSpace* cached_internal = nullptr;
    std::optional<absl::StatusOr<InternalSpace>> built_internal;
    const auto build_internal = [&] {
      credible = NotSeenFree(predicted, *map, &seen_free);
      cached_internal = state.FindInternalSpace(credible, internal_options);
      if (cached_internal == nullptr) built_internal = InternalSpace::Build(credible, internal_options);
    };
    std::vector<UncoveredPoint> frontier;
    const auto find_frontier = [&] {
      frontier = explore ? Frontier(*map, occupied, config.ground_height_m())
                         : Frontier(*map, occupied, config.ground_height_m(), esdf, kStructureReach_m,
                                    kStructureAboveGround_m);
    };
    const bool wants_frontier = explore || frontier_pass || frontier_in_coverage;
    // The surface left to cover: the observed part, then the predicted.
    UncoveredSurface uncovered, uncovered_predicted;
    const auto extract_observed = [&] {
      uncovered = ExtractObservedUncovered(*map, occupied, uncovered_options, &state.occupied_counts());
    };
    const auto extract_predicted = [&] {
      static const PointCloud3f kNone;
      PointCloud3f confident;
      uncovered_predicted = ExtractPredictedUncovered(
          *map, explore ? kNone : Confident(predicted, min_confidence, &confident, &unconfident), uncovered_options);
    };
    // The frontier, S_I and the two parts of the surface are independent
    // reads of the map and M_P, each into its own result. With more threads
    // than one they are found side by side here (the longest first); on one,
    // S_I waits for its stage below. The ESDF's update, when Plan left it
    // for here (more threads than one), runs beside them too: only the
    // frontier reads the ESDF, so it follows the update in the same task.
    const bool internal_here = use_internal && threads_ > 1;
    std::vector<std::function<void()>> tasks;
    if (state.esdf_pending()) {
      tasks.push_back([&] {
        state.FinishEsdf();
        if (wants_frontier) find_frontier();
      });
    } else if (wants_frontier) {
      tasks.push_back(find_frontier);
    }
    if (internal_here) tasks.push_back(build_internal);
    tasks.push_back(extract_predicted);
    tasks.push_back(extract_observed);
    internal::ParallelFor(static_cast<int>(tasks.size()), threads_, [&](int i) { tasks[i](); });
    AppendUncovered(uncovered_predicted, &uncovered);
    if (frontier_pass) {
      uncovered.points = std::move(frontier);
    } else if (wants_frontier) {
      uncovered.points.insert(uncovered.points.end(), frontier.begin(), frontier.end());
    }
    // The mission so far: regions given up on are not asked for again.
    v1::MissionState& next = *response.mutable_state();
    next = prev;
    next.set_cycle(prev.cycle() + 1);
    next.clear_no_viewpoint_m();
    const int64_t given_up_points = DropGivenUp(prev, &uncovered.points);
    timings->set_uncovered_ms(Ms(t, Clock::now()));
    auto* summary = response.mutable_uncovered();
    summary->set_predicted_points(uncovered.predicted_points);
    summary->set_observed_points(uncovered.observed_points);
    summary->set_total_points(uncovered.points.size());
    summary->set_observed_surface_voxels(uncovered.observed_surface_voxels);
    summary->set_covered_surface_voxels(uncovered.covered_surface_voxels);
    if (!frontier_pass && !explore) {
      // Coverage progress (MissionState.best_*): kCoverageTimeWithoutGain_s of
      // flight without 0.5 % more surface covered or observed than at the last
      // gain end the mission, whatever is left.
      const auto covered = static_cast<uint32_t>(uncovered.covered_surface_voxels);
      const auto observed = static_cast<uint32_t>(uncovered.observed_surface_voxels);
      UpdateCoverageProgress(prev, in.time_s, covered, observed, &next);
      const double since_gain_s = in.time_s - next.coverage_gain_time_s();
      if (since_gain_s >= kCoverageTimeWithoutGain_s) {
        next.set_has_target(false);
        response.set_status(v1::PLAN_STATUS_COMPLETE);
        response.set_complete(true);
        response.set_message(absl::StrFormat(
            "no more surface covered or observed in %.0f s of flight (%zu points left uncovered): what is left did "
            "not come into view",
            since_gain_s, uncovered.points.size()));
        if (final_complete != nullptr) *final_complete = true;
        return response;
      }
    }
    if (frontier_pass) {
      // The frontier is asked for while its views show more of the building:
      // the map's surface must grow by 1 % within kFrontierViewsWithoutGain
      // frontier views reached and kFrontierTimeWithoutGain_s of flight. (The
      // surface count changes a little with every depth frame; the building
      // does not.)
      const auto surface = static_cast<uint32_t>(uncovered.observed_surface_voxels);
      const bool view_reached = prev.has_target() && prev.target_is_frontier() && Reached(prev.target_view(), in.pose);
      if (surface >= 1.01 * prev.frontier_surface_voxels()) {
        next.set_frontier_surface_voxels(surface);
        next.set_frontier_views_without_gain(0);
        next.set_frontier_gain_time_s(in.time_s);
      } else {
        next.set_frontier_views_without_gain(prev.frontier_views_without_gain() + (view_reached ? 1 : 0));
      }
      const double since_gain_s = in.time_s - next.frontier_gain_time_s();
      if (next.frontier_views_without_gain() >= kFrontierViewsWithoutGain || since_gain_s >= kFrontierTimeWithoutGain_s) {
        next.set_has_target(false);
        response.set_status(v1::PLAN_STATUS_COMPLETE);
        response.set_complete(true);
        response.set_message(absl::StrFormat(
            "the frontier next to the building showed under 1 %% more surface in %d views reached and %.0f s",
            next.frontier_views_without_gain(), since_gain_s));
        return response;
      }
    }
    // S_I (above): built here on one thread, in the uncovered stage on more.
    t = Clock::now();
    static const InternalSpace kNoInternalSpace;
    const InternalSpace* internal_space = &kNoInternalSpace;
    std::string internal_note;
    if (use_internal) {
      if (!internal_here) build_internal();
      if (seen_free > 0) {
        internal_note = absl::StrCat("; S_I without the ", seen_free, " predicted points in space the map has seen free");
      }
      internal_space = cached_internal;
      if (internal_space == nullptr) {
        if (built_internal->ok()) {
          state.SetInternalSpace(credible, internal_options, **std::move(built_internal));
          internal_space = state.FindInternalSpace(credible, internal_options);
        } else {
          internal_space = &kNoInternalSpace;
          internal_note = absl::StrCat(internal_note, "; no internal space: ", built_internal->status().message());
        }
      }
    }
    const InternalSpace& internal = *internal_space;
    timings->set_ghpr_ms(Ms(t, Clock::now()));

    // The viewpoints' options and sampler (the set cover below takes its
    // admissibility and the views already taken from them too).
    ViewpointOptions vp;
    if (p.has_view_radius_min_m()) vp.radius_min_m = p.view_radius_min_m();
    if (p.has_view_radius_max_m()) vp.radius_max_m = p.view_radius_max_m();
    if (p.has_view_fan_angle_rad()) vp.fan_half_angle_rad = p.view_fan_angle_rad();
    if (p.has_view_height_range_m()) {
      vp.height_min_m = -p.view_height_range_m();
      vp.height_max_m = p.view_height_range_m();
    }
    vp.clearance_m = config.safety_margin_m();
    vp.min_height_m = config.ground_height_m() + config.min_height_m();
    // Where the drone is, and the target views it has reached, its views are
    // taken: a viewpoint there adds nothing.
    vp.avoid_radius_m = std::max(0.5, 0.5 * in.map.distinct_view_distance_m);
    vp.avoid_yaw_rad = std::max(in.map.distinct_view_angle_rad, 10.0 * M_PI / 180.0);
    if (prev.has_target() && Reached(prev.target_view(), in.pose)) {
      const Pose4 view = FromProto(prev.target_view());
      bool known = false;
      for (const v1::Pose& q : next.views_taken())
        known = known || SameView(view, FromProto(q), vp.avoid_radius_m, vp.avoid_yaw_rad);
      if (!known) {
        if (next.views_taken_size() >= kViewsTakenKept) next.mutable_views_taken()->DeleteSubrange(0, 1);
        *next.add_views_taken() = prev.target_view();
      }
    }
    vp.avoid_poses = {in.pose};
    for (const v1::Pose& q : next.views_taken()) vp.avoid_poses.push_back(FromProto(q));
    if (config.has_flight_bounds()) vp.flight_bounds_m = FromProto(config.flight_bounds());
    const PinholeCamera camera = PinholeCamera::FromProto(config.capture_camera());
    std::function<bool(const Eigen::Vector3d&)> inside, occluder;
    if (!internal.empty()) {
      // No viewpoint in S_I or within the safety margin of it. (Not even
      // where the map has seen free space: S_I is the prediction's blurred
      // shell, 15-30 % of it seen free on village_house, and views and sight
      // lines let in there aimed at predicted points inside the real walls:
      // that mission fell from 89.6 % COMPLETE to 54 % on the stall rule.)
      inside = [&internal](const Eigen::Vector3d& q) { return internal.WithinClearance(q); };
      // Sight lines stop at S_I (its shell is the surface M_P shows).
      occluder = [&internal](const Eigen::Vector3d& q) { return internal.Contains(q); };
      // The surface is a cell or two thick on the grid: a sight line may end inside it.
      vp.occlusion_tolerance_m = std::max(vp.occlusion_tolerance_m, 2.5 * internal.cell_m());
    }
    const ViewpointSampler sampler(map, esdf, camera, config.capture_camera().pitch_rad(), vp, inside,
                                   occluder);
    t = Clock::now();
    ClusteringOptions cluster_options;
    if (p.has_cluster_size_m()) cluster_options.max_extent_m = p.cluster_size_m();
    if (p.has_cluster_normal_angle_rad()) cluster_options.normal_angle_rad = p.cluster_normal_angle_rad();
    if (explore || frontier_pass) {
      // Frontier points are sparse (one per 0.4 m cell): neighbours lie further apart.
      cluster_options.neighbour_radius_m = kFrontierNeighbour_m;
      cluster_options.min_points = frontier_pass ? kFrontierClusterPoints : 4;
      cluster_options.max_clusters = 60;
    }
    if (p.has_max_global_clusters()) cluster_options.max_clusters = static_cast<int>(p.max_global_clusters());
    std::vector<SurfaceClusterInfo> clusters;
    std::vector<char> frontier_cluster;  // a cluster of frontier points (the rest: surface)
    // The frontier in coverage plans is sparser (one point per 0.4 m cell)
    // and is clustered like the frontier pass's.
    ClusteringOptions frontier_options = cluster_options;
    frontier_options.neighbour_radius_m = kFrontierNeighbour_m;
    frontier_options.min_points = kFrontierClusterPoints;
    frontier_options.max_clusters = 60;
    // Per cluster, the set-cover view it is made of (cover.views), -1: none
    // (the cluster's viewpoint is sampled).
    std::vector<int> cover_view_of;
    SurfaceCover cover;
    int64_t seen_by_views_taken = 0;  // points left out: two views taken see them
    const bool set_cover = !explore && !frontier_pass && p.has_enable_set_cover_views() && p.enable_set_cover_views();
    if (set_cover) {
      // The surface clustered as below (the clustering drops stray points),
      // then the clusters' points covered together: a cluster per set-cover
      // view (the points it covers), and what is left of the clusters
      // without one keeps its own viewpoint. The frontier apart, as below.
      std::vector<UncoveredPoint> part[2];
      std::vector<uint32_t> index[2];
      for (std::size_t i = 0; i < uncovered.points.size(); ++i) {
        const bool frontier = uncovered.points[i].frontier;
        if (!frontier_in_coverage && frontier) continue;
        part[frontier].push_back(uncovered.points[i]);
        index[frontier].push_back(static_cast<uint32_t>(i));
      }
      std::vector<SurfaceClusterInfo> surface_clusters = ClusterSurface(part[0], cluster_options);
      std::vector<UncoveredPoint> clustered;
      for (const SurfaceClusterInfo& c : surface_clusters)
        for (uint32_t m : c.members) clustered.push_back(part[0][m]);
      absl::StatusOr<std::vector<int>> covered_by =
          CoverViews(clustered, *map, *esdf, config, vp, inside, occluder, prev, threads_, &cover, stop);
      if (!covered_by.ok()) return covered_by.status();
      std::vector<std::vector<uint32_t>> view_members(cover.views.size());
      std::size_t at = 0;
      std::vector<SurfaceClusterInfo> rest;
      for (const SurfaceClusterInfo& c : surface_clusters) {
        std::vector<uint32_t> left;
        for (uint32_t m : c.members) {
          const int k = (*covered_by)[at++];
          if (k == kSeenByViewsTaken) {
            ++seen_by_views_taken;
            continue;
          }
          (k >= 0 ? view_members[k] : left).push_back(index[0][m]);
        }
        if (static_cast<int>(left.size()) >= cluster_options.min_points) rest.push_back(ClusterOf(uncovered.points, std::move(left)));
      }
      for (std::size_t k = 0; k < cover.views.size(); ++k) {
        if (view_members[k].empty()) continue;
        clusters.push_back(ClusterOf(uncovered.points, std::move(view_members[k])));
        frontier_cluster.push_back(false);
        cover_view_of.push_back(static_cast<int>(k));
      }
      for (SurfaceClusterInfo& c : rest) {
        clusters.push_back(std::move(c));
        frontier_cluster.push_back(false);
        cover_view_of.push_back(-1);
      }
      if (frontier_in_coverage) {
        for (SurfaceClusterInfo& c : ClusterSurface(part[1], frontier_options)) {
          for (uint32_t& m : c.members) m = index[1][m];
          clusters.push_back(std::move(c));
          frontier_cluster.push_back(true);
          cover_view_of.push_back(-1);
        }
      }
    } else if (frontier_in_coverage) {
      // Surface and frontier apart (frontier_options above).
      for (const bool frontier : {false, true}) {
        std::vector<UncoveredPoint> part;
        std::vector<uint32_t> index;
        for (std::size_t i = 0; i < uncovered.points.size(); ++i) {
          if (uncovered.points[i].frontier != frontier) continue;
          part.push_back(uncovered.points[i]);
          index.push_back(static_cast<uint32_t>(i));
        }
        for (SurfaceClusterInfo& c : ClusterSurface(part, frontier ? frontier_options : cluster_options)) {
          for (uint32_t& m : c.members) m = index[m];
          clusters.push_back(std::move(c));
          frontier_cluster.push_back(frontier);
          cover_view_of.push_back(-1);
        }
      }
    } else {
      clusters = ClusterSurface(uncovered.points, cluster_options);
      frontier_cluster.assign(clusters.size(), frontier_pass);
      cover_view_of.assign(clusters.size(), -1);
    }
    timings->set_clustering_ms(Ms(t, Clock::now()));
    next.set_frontier_clusters(static_cast<uint32_t>(std::count(frontier_cluster.begin(), frontier_cluster.end(), 1)));
    const std::string given_up_note =
        given_up_points > 0 ? absl::StrCat("; ", GivenUpSummary(prev), ", ", given_up_points, " points in them") : "";
    if (clusters.empty()) {
      next.set_has_target(false);
      response.set_status(v1::PLAN_STATUS_COMPLETE);
      response.set_complete(true);
      response.set_message(absl::StrCat(explore         ? "nothing left to explore"
                                        : frontier_pass ? "no frontier left next to the building"
                                                        : "no uncovered surface left",
                                        given_up_note));
      return response;
    }
    // The last target: still uncovered although the drone reached its view?
    std::vector<char> excluded(clusters.size(), 0);
    int same_target = -1;
    if (prev.has_target()) {
      same_target = NearestCluster(clusters, FromProto(prev.target_centroid_m()), kSameTarget_m);
      if (same_target >= 0 && Reached(prev.target_view(), in.pose)) {
        next.set_target_views_reached(prev.target_views_reached() + 1);
        if (next.target_views_reached() >=
            (frontier_pass || frontier_cluster[same_target] ? kFrontierViewsBeforeGivingUp : kViewsBeforeGivingUp)) {
          GiveUp(clusters[same_target], uncovered.points, v1::GIVE_UP_REASON_UNVIEWABLE, in.time_s, &next);
          excluded[same_target] = 1;
        }
      }
    }

    // The best viewpoint of every cluster.
    t = Clock::now();
    std::vector<Pose4> viewpoints;
    std::vector<int> viewpoint_cluster;
    std::vector<std::vector<Eigen::Vector3f>> cluster_points(clusters.size());
    for (std::size_t c = 0; c < clusters.size(); ++c)
      for (uint32_t i : clusters[c].members) cluster_points[c].push_back(uncovered.points[i].position_m);
    // Every cluster's best viewpoint, on `threads_` threads: each writes its
    // own slot, so the plan is the same whatever the thread count.
    std::vector<ScoredViewpoint> best(clusters.size());
    std::vector<char> found(clusters.size(), 0);
    std::atomic<bool> stopped{false};
    internal::ParallelFor(static_cast<int>(clusters.size()), threads_, [&](int c) {
      if (stopped.load(std::memory_order_relaxed) || excluded[c]) return;
      if (cover_view_of[c] >= 0) {  // the set cover's view: it sees the cluster's points
        best[c].pose = cover.views[cover_view_of[c]].pose;
        best[c].visibility_ratio = 1.0;
        found[c] = 1;
        return;
      }
      found[c] = sampler.Best(clusters[c], cluster_points[c], &best[c]);
      if (stop.ShouldStop()) stopped = true;
    });
    if (absl::Status s = stop.Check("viewpoint sampling"); !s.ok()) return s;
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      auto* cluster = response.add_clusters();
      cluster->set_id(c);
      ToProto(clusters[c].centroid_m.cast<double>(), cluster->mutable_centroid_m());
      ToProto(clusters[c].normal.cast<double>(), cluster->mutable_normal());
      cluster->set_points(clusters[c].members.size());
      if (excluded[c]) continue;
      if (!found[c] || best[c].visibility_ratio <= 0) {
        // No admissible viewpoint: given up when the last plan found none either.
        bool before = false;
        for (const v1::Vec3& q : prev.no_viewpoint_m())
          before = before || (FromProto(q) - clusters[c].centroid_m.cast<double>()).norm() <= kSameTarget_m;
        if (before) {
          GiveUp(clusters[c], uncovered.points, v1::GIVE_UP_REASON_NO_VIEWPOINT, in.time_s, &next);
          excluded[c] = 1;
        } else {
          ToProto(clusters[c].centroid_m.cast<double>(), next.add_no_viewpoint_m());
        }
        continue;
      }
      viewpoints.push_back(best[c].pose);
      viewpoint_cluster.push_back(static_cast<int>(c));
      auto* v = response.add_global_viewpoints();
      *v->mutable_pose() = ToProto(best[c].pose);
      v->set_cluster_id(c);
      v->set_visibility_ratio(best[c].visibility_ratio);
    }
    timings->set_viewpoints_ms(Ms(t, Clock::now()));
    if (viewpoints.empty()) {
      next.set_has_target(false);
      if (next.no_viewpoint_m_size() == 0) {  // every cluster given up just now
        response.set_status(v1::PLAN_STATUS_COMPLETE);
        response.set_complete(true);
        response.set_message(absl::StrCat(frontier_pass ? "no frontier next to the building left that a view can reach; "
                                                        : "nothing left that can be covered; ",
                                          GivenUpSummary(next)));
        return response;
      }
      response.set_status(v1::PLAN_STATUS_NO_PATH);
      response.set_message(absl::StrCat(clusters.size(), " clusters left, none with an admissible viewpoint (",
                                        next.no_viewpoint_m_size(),
                                        " given up if the next plan finds none either)", given_up_note));
      return response;
    }

    // The global tour.
    // Unknown space is flyable (the prediction says where the building is),
    // except near the drone, where it must have been seen free, and inside
    // the predicted building (S_I).
    const double known_free_radius_m = p.has_known_free_radius_m() ? p.known_free_radius_m() : kKnownFreeRadius_m;
    PathOptions path_options;
    path_options.clearance_m = config.safety_margin_m();
    path_options.unknown_is_free = true;
    path_options.known_free_center_m = in.pose.position_m;
    path_options.known_free_radius_m = known_free_radius_m;
    // (Unless the drone is inside S_I: then the prediction is wrong there,
    // the drone is in free space, and S_I would hold it in place.)
    if (!internal.empty() && !internal.Contains(in.pose.position_m)) {
      path_options.forbidden = [&internal](const Eigen::Vector3d& q) { return internal.Contains(q); };
    }
    path_options.blind =
        BlindMovesOfCamera(config.depth_camera().pitch_rad(), config.depth_camera().vfov_rad(),
                           config.ground_height_m(), map, esdf);
    if (p.has_astar_time_budget_ms()) path_options.time_budget_ms = p.astar_time_budget_ms();
    const PathFinder paths(map, esdf, path_options);
    GlobalTourOptions tour_options;
    if (p.has_beta1()) tour_options.beta1 = p.beta1();
    if (p.has_beta2()) tour_options.beta2 = p.beta2();
    if (p.has_enable_consistency_cost()) tour_options.consistency_cost = p.enable_consistency_cost();
    tour_options.v_max_mps = config.limits().max_velocity_mps();
    tour_options.yaw_rate_radps = config.limits().max_yaw_rate_radps();
    tour_options.threads = threads_;
    if (p.has_atsp_time_budget_ms()) tour_options.atsp.time_budget = absl::Milliseconds(p.atsp_time_budget_ms());
    auto tour = PlanGlobalTour(in.pose, in.last_global_direction, viewpoints, paths, tour_options, stop);
    if (!tour.ok()) return tour.status();
    timings->set_cost_matrix_ms(tour->cost_matrix_ms);
    timings->set_atsp_ms(tour->atsp_ms);
    // The committed tour, unless the new one is clearly cheaper: the order
    // must not flip from one side of the building to the other between cycles.
    std::vector<Eigen::Vector3d> viewpoint_centroids;
    for (int c : viewpoint_cluster) viewpoint_centroids.push_back(clusters[c].centroid_m.cast<double>());
    bool carried = false;
    const bool committed = !p.has_enable_committed_tour() || p.enable_committed_tour();
    if (const std::vector<int> kept = committed ? CarriedOrder(prev, viewpoint_centroids, tour->costs) : std::vector<int>();
        !kept.empty()) {
      if (OpenPathCost(tour->costs, kept) <= (1.0 + kTourHysteresis) * OpenPathCost(tour->costs, tour->order)) {
        carried = kept != tour->order;
        tour->order = kept;
      }
    }
    next.clear_tour_m();
    next.clear_cover_views();
    for (int i : tour->order) {
      response.add_global_tour(i);
      ToProto(viewpoint_centroids[i], next.add_tour_m());
      if (const int k = cover_view_of[viewpoint_cluster[i]]; k >= 0) {
        v1::CoverPair* pair = next.add_cover_views();
        ToProto(cover.views[k].pair_start_m, pair->mutable_start_m());
        ToProto(cover.views[k].pair_end_m, pair->mutable_end_m());
        pair->set_yaw_rad(cover.views[k].pose.yaw_rad);
      }
    }
    // The local path and the trajectory to the next best view; when no
    // trajectory gets there, to the tour's next targets (a few), so one
    // unreachable view does not hold the drone.
    LocalPlannerOptions local_options;
    if (p.has_alpha1()) local_options.alpha1 = p.alpha1();
    if (p.has_epsilon_d_rad()) local_options.epsilon_d_rad = p.epsilon_d_rad();
    if (p.has_kappa()) local_options.kappa = p.kappa();
    local_options.motion = tour_options;
    const bool local_mvs = !p.has_enable_local_mvs() || p.enable_local_mvs();
    double local_ms = 0.0, trajectory_ms = 0.0;
    // The local path to viewpoint `nbv`.
    // The straight line to `goal`, or A*'s waypoints where it is not free,
    // turning toward the goal's yaw along the way.
    const auto route_to = [&](const Pose4& from, const Pose4& goal) {
      std::vector<Pose4> route = {from, goal};
      if (paths.SegmentFree(from.position_m, goal.position_m)) return route;
      const PathResult found = paths.FindPath(from.position_m, goal.position_m, stop);
      if (!found.found() || found.waypoints_m.size() <= 2) return route;
      route.clear();
      const double total_yaw = NormalizeAngle(goal.yaw_rad - from.yaw_rad);
      double along = 0.0;
      for (std::size_t w = 0; w < found.waypoints_m.size(); ++w) {
        if (w > 0) along += (found.waypoints_m[w] - found.waypoints_m[w - 1]).norm();
        Pose4 pose;
        pose.position_m = found.waypoints_m[w];
        pose.yaw_rad = NormalizeAngle(from.yaw_rad + total_yaw * along / std::max(found.length_m, 1e-9));
        route.push_back(pose);
      }
      return route;
    };
    const auto local_path_to = [&](int nbv) -> absl::StatusOr<std::vector<Pose4>> {
      const Pose4& goal = viewpoints[nbv];
      if (const int k = cover_view_of[viewpoint_cluster[nbv]]; k >= 0) {
        // A set-cover view: its pair's segment, entered from the nearer end
        // (the two images the cover counted on).
        const CoverView& view = cover.views[k];
        Pose4 near = goal, far = goal;
        near.position_m = view.pair_start_m;
        far.position_m = view.pair_end_m;
        if ((far.position_m - in.pose.position_m).norm() < (near.position_m - in.pose.position_m).norm()) {
          std::swap(near, far);
        }
        std::vector<Pose4> local = route_to(in.pose, near);
        local.push_back(far);
        return local;
      }
      std::vector<Pose4> local = {in.pose, goal};
      if (local_mvs) {
        const SurfaceClusterInfo& target = clusters[viewpoint_cluster[nbv]];
        const std::vector<SurfaceClusterInfo> subs =
            Subdivide(target, uncovered.points, 3, in.pose.position_m.cast<float>());
        std::vector<std::vector<Eigen::Vector3f>> sub_points(subs.size());
        for (std::size_t k = 0; k < subs.size(); ++k)
          for (uint32_t i : subs[k].members) sub_points[k].push_back(uncovered.points[i].position_m);
        auto path = PlanLocalPath(in.pose, goal, subs, sub_points, sampler, paths, local_options, stop);
        if (path.ok()) {
          local = path->poses;
        } else if (path.status().code() == absl::StatusCode::kDeadlineExceeded ||
                   path.status().code() == absl::StatusCode::kCancelled) {
          return path.status();
        }
      }
      // No free straight line to the next best view: go by A*'s waypoints.
      if (local.size() == 2) local = route_to(in.pose, goal);
      return local;
    };
    // The trajectory: a minimum-time B-spline through the local path, checked
    // against the map and the limits.
    TrajectoryProblem problem;
    problem.start.velocity_mps = in.velocity_mps;
    problem.start.acceleration_mps2 = in.acceleration_mps2;
    problem.map = map;
    problem.esdf = esdf;
    problem.limits.max_velocity_mps = config.limits().max_velocity_mps();
    problem.limits.max_acceleration_mps2 = config.limits().max_acceleration_mps2();
    problem.limits.max_yaw_rate_radps = config.limits().max_yaw_rate_radps();
    problem.clearance_m = std::min(config.safety_margin_m(), esdf->max_distance_m());
    problem.desired_clearance_m = std::min(std::max(problem.clearance_m, 0.8), esdf->max_distance_m());
    // Rejected only below 60 % of the margin (0.3 m of 0.5): the viewpoints
    // and A* paths keep the full margin, but the smooth curve through them
    // came 0.40-0.45 m from a wall in narrow places, and the same NO_PATH
    // then repeated until the mission gave up (3 of 10 benchmark runs).
    problem.validation_clearance_m = kValidationShareOfMargin * problem.clearance_m;
    problem.unknown_is_free = true;
    problem.known_free_radius_m = known_free_radius_m;
    problem.forbidden = path_options.forbidden;
    problem.blind = path_options.blind;

    absl::StatusOr<TrajectoryResult> trajectory = absl::UnknownError("no target tried");
    std::vector<Pose4> local;
    std::string trajectory_error;
    int nbv = tour->order.front(), tried = 0;
    // The first kTargetsTried targets of the tour in turn, until one gets a
    // usable trajectory; the first target's failure is the one reported.
    const auto try_targets = [&]() -> absl::Status {
      tried = 0;
      for (int k = 0; k < std::min<int>(kTargetsTried, tour->order.size()); ++k) {
        const int candidate = tour->order[k];
        t = Clock::now();
        auto path = local_path_to(candidate);
        if (!path.ok()) return path.status();
        local_ms += Ms(t, Clock::now());
        t = Clock::now();
        problem.waypoints = LookWhereYouFly(*path, *map);
        auto attempt = OptimizeTrajectory(problem, TrajectoryOptions(), stop);
        trajectory_ms += Ms(t, Clock::now());
        ++tried;
        std::string error;
        if (!attempt.ok()) {
          // Out of time or cancelled: say so. Anything else (e.g. a diverged
          // optimisation) is this plan's failure, not the request's: no path now.
          if (absl::IsDeadlineExceeded(attempt.status()) || absl::IsCancelled(attempt.status())) {
            return attempt.status();
          }
          error = absl::StrCat("; trajectory optimisation failed: ", attempt.status().message());
          TrajectoryResult failed;
          failed.summary.status = TrajectoryStatus::kFailed;
          attempt = std::move(failed);
        }
        const bool usable = Usable(attempt->summary);
        if (k == 0 || usable) {
          nbv = candidate;
          local = *std::move(path);
          trajectory = std::move(attempt);
          trajectory_error = error;
        }
        if (usable) break;
      }
      return absl::OkStatus();
    };
    if (absl::Status s = try_targets(); !s.ok()) return s;
    // When the known-free ball blocks every target, the drone stands in space
    // it has not seen (it flew in where unknown counted as free): plan once
    // more without the ball, guarded by the client's safety monitor, rather
    // than hold there for ever.
    bool unseen_fallback = false;
    if (!Usable(trajectory->summary) && trajectory->summary.unseen_near_start) {
      problem.known_free_radius_m = 0.0;
      unseen_fallback = true;
      if (absl::Status s = try_targets(); !s.ok()) return s;
    }
    // A trajectory safe for a while and not further on is flown as far as it
    // is safe (CutToSafePrefix): on seed 7006 a drone that had climbed into
    // unseen space got no usable trajectory for 15 plans in a row (each failed
    // 17-24 s along) and the mission ended there.
    const bool prefix =
        !Usable(trajectory->summary) &&
        CutToSafePrefix(&*trajectory, 0.8 * config.limits().max_acceleration_mps2(),
                        [&paths](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return paths.SegmentFree(a, b); });
    timings->set_local_ms(local_ms);
    timings->set_trajectory_ms(trajectory_ms);
    // A set-cover view is reached at the end of its pair, where its local
    // path ends (the middle is half the baseline, 0.5 m or more, away).
    const Pose4 target_view =
        cover_view_of[viewpoint_cluster[nbv]] >= 0 && !local.empty() ? local.back() : viewpoints[nbv];
    ToProto((target_view.position_m - in.pose.position_m).normalized(), response.mutable_global_direction());
    for (const Pose4& pose : local) {
      auto* v = response.add_local_path();
      *v->mutable_pose() = ToProto(pose);
    }
    // The target for the next plan: its views reached and failures carry
    // over while it stays the same target.
    {
      const SurfaceClusterInfo& target = clusters[viewpoint_cluster[nbv]];
      const bool same = viewpoint_cluster[nbv] == same_target;
      const bool usable = Usable(trajectory->summary);
      next.set_has_target(true);
      next.set_target_is_frontier(frontier_pass);
      ToProto(target.centroid_m.cast<double>(), next.mutable_target_centroid_m());
      *next.mutable_target_view() = ToProto(target_view);
      if (!same) next.set_target_views_reached(0);
      next.set_target_plans(same ? prev.target_plans() + 1 : 1);
      // Failures count plans in a row without any trajectory, whichever
      // target came first: two unreachable targets taking turns must not
      // hold the drone for ever. After three, every target this plan tried
      // is given up.
      next.set_target_failures(usable ? 0 : prev.target_failures() + 1);
      const uint32_t attempts = CountAttempt(target.centroid_m.cast<double>(), &next);
      const bool unreachable = !usable && next.target_failures() >= kFailuresBeforeGivingUp;
      const bool no_progress =
          usable && (next.target_plans() >= kPlansBeforeGivingUp || attempts >= kAttemptsBeforeGivingUp);
      if (unreachable) {
        for (int k = 0; k < tried; ++k) {
          GiveUp(clusters[viewpoint_cluster[tour->order[k]]], uncovered.points, v1::GIVE_UP_REASON_UNREACHABLE,
                 in.time_s, &next);
        }
      } else if (no_progress) {
        GiveUp(target, uncovered.points, v1::GIVE_UP_REASON_NO_PROGRESS, in.time_s, &next);
      }
      if (unreachable || no_progress) {
        next.set_has_target(false);
        next.set_target_failures(0);
        next.set_target_views_reached(0);
        next.set_target_plans(0);
      }
    }
    const TrajectorySummary& ts = trajectory->summary;
    if (ts.status != TrajectoryStatus::kFailed) {
      auto* out = response.mutable_trajectory();
      const SplineTrajectory& spline = trajectory->trajectory;
      out->set_start_time_s(in.time_s);
      out->set_duration_s(prefix ? ts.duration_s : spline.duration_s());
      if (!prefix) {  // a prefix is its samples only: the spline goes on past the stop
        out->set_degree(spline.position.degree());
        out->set_knot_span_s(spline.knot_span_s());
        const Eigen::MatrixXd& cp = spline.position.control_points();
        for (int i = 0; i < cp.cols(); ++i)
          for (int a = 0; a < 3; ++a) out->add_control_points_m(cp(a, i));
        out->set_yaw_degree(spline.yaw.degree());
        const Eigen::MatrixXd& yp = spline.yaw.control_points();
        for (int i = 0; i < yp.cols(); ++i) out->add_yaw_control_points_rad(yp(0, i));
      }
      const SampledTrajectory& samples = trajectory->samples;
      out->set_sample_period_s(samples.period_s);
      for (std::size_t k = 0; k < samples.positions_m.size(); ++k) {
        for (int a = 0; a < 3; ++a) {
          out->add_sample_positions_m(samples.positions_m[k][a]);
          out->add_sample_velocities_mps(samples.velocities_mps[k][a]);
        }
        out->add_sample_yaws_rad(samples.yaws_rad[k]);
      }
    }
    const std::string what = absl::StrCat(explore         ? "exploring: "
                                          : frontier_pass ? "surface covered, the frontier next to the building: "
                                                          : "",
                                          uncovered.points.size(),
                                          " uncovered points in ", clusters.size(), " clusters (",
                                          frontier_in_coverage
                                              ? absl::StrCat(next.frontier_clusters(),
                                                             " of the frontier next to the building; ")
                                              : "",
                                          uncovered.hidden_points,
                                          " predicted points hidden behind the map's surface and ",
                                          uncovered.unviewable_points, " facing the ground left out",
                                          outside_map > 0 ? absl::StrCat(", ", outside_map, " outside the map ignored") : "",
                                          unconfident > 0 ? absl::StrCat(", ", unconfident, " predicted points below ",
                                                                         min_confidence, " confidence")
                                                          : "",
                                          "), ", viewpoints.size(),
                                          " viewpoints",
                                          set_cover ? absl::StrCat(" (", cover.views.size(), " by set cover",
                                                                   seen_by_views_taken > 0
                                                                       ? absl::StrCat("; ", seen_by_views_taken,
                                                                                      " points two views taken see left out")
                                                                       : "",
                                                                   ")")
                                                    : "",
                                          carried ? " in the committed tour's order" : "",
                                          "; trajectory ", TrajectoryStatusName(ts.status), " (",
                                          ts.duration_s, " s",
                                          tried <= 1                                  ? ""
                                          : Usable(ts)
                                              ? absl::StrCat(", to tour target ", tried, ": none to the ", tried - 1, " before")
                                              : absl::StrCat(", none to the first ", tried, " tour targets"),
                                          unseen_fallback ? "; unseen space near the drone allowed: no trajectory kept to seen space" : "",
                                          ")", trajectory_error, given_up_note);
    switch (ts.status) {
      case TrajectoryStatus::kOk:
        response.set_status(v1::PLAN_STATUS_OK);
        break;
      case TrajectoryStatus::kInfeasible:
        response.set_status(v1::PLAN_STATUS_APPROXIMATE);
        response.set_approximate(true);
        break;
      case TrajectoryStatus::kCollision:
      case TrajectoryStatus::kFailed:
        response.set_status(v1::PLAN_STATUS_NO_PATH);
        break;
    }
    if (ts.cut_short) response.set_approximate(true);
    response.set_message(absl::StrCat(ts.message.empty() ? what : absl::StrCat(what, ": ", ts.message), internal_note));
    return response;
  }

  const int threads_;
  std::unique_ptr<DroneCache> cache_;  // null: every request from scratch
};

}  // namespace

std::unique_ptr<Planner> MakeHierarchicalPlanner(const HierarchicalPlannerOptions& options) {
  return std::make_unique<HierarchicalPlanner>(options);
}
std::unique_ptr<Planner> MakeHierarchicalPlanner() { return MakeHierarchicalPlanner(HierarchicalPlannerOptions()); }

}  // namespace predrecon::planner
