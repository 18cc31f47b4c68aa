#include "planner_service/offline_planner.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <cmath>
#include <optional>
#include <queue>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/proto_convert.h"
#include "planner_service/internal/parallel_for.h"
#include "planner_service/viewpoints.h"
#include "predrecon/v1/offline.pb.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

int64_t CellKey(const Eigen::Vector3d& p, double cell) {
  const Eigen::Vector3i c = (p / cell).array().floor().cast<int>();
  return (int64_t{c.x()} + (1 << 20)) | ((int64_t{c.y()} + (1 << 20)) << 21) | ((int64_t{c.z()} + (1 << 20)) << 42);
}

// A candidate view: two capture poses at one yaw, a sideways baseline apart.
struct Candidate {
  Pose4 mid;
  Eigen::Vector3d a, b;
  std::vector<int> covers;  // surface samples the pair covers
  double weight = 1.0;      // of its gain in the greedy's choice
};

// The coverage model shared by candidates and by CoveredByViews.
class Visibility {
 public:
  Visibility(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
             std::function<bool(const Eigen::Vector3d&)> reachable = {})
      : problem_(problem),
        options_(options),
        cos_max_incidence_(std::cos(options.max_incidence_angle_rad)),
        reachable_(std::move(reachable)) {
    PinholeCamera camera = problem.camera;
    camera.min_range_m = std::max(camera.min_range_m, options.min_range_m);
    camera.max_range_m = options.range_share * camera.max_range_m;
    ViewpointOptions vo;
    vo.clearance_m = options.clearance_m;
    vo.occlusion_tolerance_m = options.occlusion_tolerance_m;
    const Eigen::Vector3d margin(options.bounds_margin_m, options.bounds_margin_m, 0.0);
    vo.flight_bounds_m = Bounds3d(problem.flight_bounds_m.min() + margin,
                                  problem.flight_bounds_m.max() - margin - Eigen::Vector3d(0, 0, options.bounds_margin_m));
    vo.min_height_m = problem.min_z_m;
    sampler_ = std::make_unique<ViewpointSampler>(problem.map, problem.esdf, camera, problem.camera_pitch_rad, vo,
                                                  problem.forbidden, problem.occluder);
  }

  bool Admissible(const Eigen::Vector3d& p) const { return sampler_->Admissible(p) && (!reachable_ || reachable_(p)); }

  // Whether the pose sees sample i usably (frustum, range, incidence, sight line).
  bool Sees(const Pose4& pose, const Eigen::Isometry3d& T_C_W, int i) const {
    const Eigen::Vector3f& s = problem_.surface.points_m[i];
    const Eigen::Vector3d to_camera = pose.position_m - s.cast<double>();
    const double range = to_camera.norm();
    if (range < 1e-6) return false;
    if (problem_.surface.normals[i].cast<double>().dot(to_camera) < cos_max_incidence_ * range) return false;
    return sampler_->Visible(pose, T_C_W, s);
  }

  // The samples both poses see from directions the triangulation angle apart.
  std::vector<int> PairCovers(const Pose4& a, const Pose4& b) const {
    const Eigen::Isometry3d Ta = CameraPoseInWorld(a, problem_.camera_pitch_rad).inverse();
    const Eigen::Isometry3d Tb = CameraPoseInWorld(b, problem_.camera_pitch_rad).inverse();
    const double cos_min_angle = std::cos(options_.min_triangulation_angle_rad);
    std::vector<int> out;
    const int n = static_cast<int>(problem_.surface.size());
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d s = problem_.surface.points_m[i].cast<double>();
      const Eigen::Vector3d ra = (a.position_m - s).normalized(), rb = (b.position_m - s).normalized();
      if (ra.dot(rb) > cos_min_angle) continue;
      if (Sees(a, Ta, i) && Sees(b, Tb, i)) out.push_back(i);
    }
    return out;
  }

 private:
  const OfflinePlanProblem& problem_;
  const OfflinePlannerOptions& options_;
  double cos_max_incidence_;
  std::function<bool(const Eigen::Vector3d&)> reachable_;
  std::unique_ptr<ViewpointSampler> sampler_;
};

// The flown coverage model, kept up to date while the tour changes: the
// images taken along each leg of the tour (a straight line from the last
// view to the next view's pair, every `spacing_m`, the yaw turning
// uniformly, then the pair itself), and per target sample the directions
// those images see it from. A sample is covered when two of them are the
// triangulation angle apart (as CoveredByViews).
class FlownCoverage {
 public:
  struct Leg {
    std::vector<int> samples;
    std::vector<Eigen::Vector3f> directions;  // unit, sample -> camera
  };

  FlownCoverage(const Visibility& visibility, const OfflinePlanProblem& problem, std::vector<int> targets,
                double spacing_m, double min_angle_rad)
      : visibility_(visibility),
        problem_(problem),
        targets_(std::move(targets)),
        spacing_m_(spacing_m),
        cos_min_angle_(static_cast<float>(std::cos(min_angle_rad))),
        seen_(problem.surface.size()) {}

  // The images from `from` to the view (`entry` the pair's end nearer to `from`).
  Leg Along(const Pose4& from, const Pose4& view, const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
    const bool forward = (a - from.position_m).norm() <= (b - from.position_m).norm();
    const Eigen::Vector3d entry = forward ? a : b, exit = forward ? b : a;
    std::vector<Pose4> images;
    const double length = (entry - from.position_m).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(length / spacing_m_)));
    const double turn = NormalizeAngle(view.yaw_rad - from.yaw_rad);
    for (int k = 1; k <= steps; ++k) {
      const double u = static_cast<double>(k) / steps;
      Pose4 p;
      p.position_m = from.position_m + u * (entry - from.position_m);
      p.yaw_rad = from.yaw_rad + u * turn;
      images.push_back(p);
    }
    const int pair_steps = std::max(1, static_cast<int>(std::ceil((exit - entry).norm() / spacing_m_)));
    for (int k = 1; k <= pair_steps; ++k) {
      Pose4 p = view;
      p.position_m = entry + (static_cast<double>(k) / pair_steps) * (exit - entry);
      images.push_back(p);
    }
    Leg leg;
    const double range = problem_.camera.max_range_m;
    for (const Pose4& image : images) {
      const Eigen::Isometry3d T = CameraPoseInWorld(image, problem_.camera_pitch_rad).inverse();
      for (int i : targets_) {
        const Eigen::Vector3d s = problem_.surface.points_m[i].cast<double>();
        if ((image.position_m - s).squaredNorm() > range * range) continue;
        if (!visibility_.Sees(image, T, i)) continue;
        leg.samples.push_back(i);
        leg.directions.push_back((image.position_m - s).normalized().cast<float>());
      }
    }
    return leg;
  }

  void Add(int id, Leg leg) {
    for (size_t k = 0; k < leg.samples.size(); ++k) seen_[leg.samples[k]].push_back({id, leg.directions[k]});
    legs_[id] = std::move(leg);
  }

  void Remove(int id) {
    auto it = legs_.find(id);
    if (it == legs_.end()) return;
    for (int i : it->second.samples) {
      auto& list = seen_[i];
      list.erase(std::remove_if(list.begin(), list.end(), [id](const auto& e) { return e.first == id; }), list.end());
    }
    legs_.erase(it);
  }

  // Covered samples gained (negative: lost) if the legs `removed` gave way to `added`.
  int Change(const std::vector<int>& removed, const std::vector<const Leg*>& added) const {
    absl::flat_hash_map<int, std::vector<Eigen::Vector3f>> extra;
    for (const Leg* leg : added) {
      for (size_t k = 0; k < leg->samples.size(); ++k) extra[leg->samples[k]].push_back(leg->directions[k]);
    }
    absl::flat_hash_set<int> affected;
    for (int id : removed) {
      auto it = legs_.find(id);
      if (it != legs_.end()) affected.insert(it->second.samples.begin(), it->second.samples.end());
    }
    for (const auto& [i, dirs] : extra) affected.insert(i);
    int change = 0;
    std::vector<Eigen::Vector3f> dirs;
    for (int i : affected) {
      dirs.clear();
      for (const auto& [id, d] : seen_[i]) dirs.push_back(d);
      const bool before = AnyPairApart(dirs);
      dirs.clear();
      for (const auto& [id, d] : seen_[i]) {
        if (std::find(removed.begin(), removed.end(), id) == removed.end()) dirs.push_back(d);
      }
      if (auto it = extra.find(i); it != extra.end()) dirs.insert(dirs.end(), it->second.begin(), it->second.end());
      change += static_cast<int>(AnyPairApart(dirs)) - static_cast<int>(before);
    }
    return change;
  }

  int Covered() const {
    int covered = 0;
    std::vector<Eigen::Vector3f> dirs;
    for (int i : targets_) {
      dirs.clear();
      for (const auto& [id, d] : seen_[i]) dirs.push_back(d);
      covered += AnyPairApart(dirs);
    }
    return covered;
  }

 private:
  bool AnyPairApart(const std::vector<Eigen::Vector3f>& dirs) const {
    for (size_t a = 0; a < dirs.size(); ++a) {
      for (size_t b = a + 1; b < dirs.size(); ++b) {
        if (dirs[a].dot(dirs[b]) <= cos_min_angle_) return true;
      }
    }
    return false;
  }

  const Visibility& visibility_;
  const OfflinePlanProblem& problem_;
  const std::vector<int> targets_;
  const double spacing_m_;
  const float cos_min_angle_;
  std::vector<std::vector<std::pair<int, Eigen::Vector3f>>> seen_;
  absl::flat_hash_map<int, Leg> legs_;
};

using SegmentFreeFn = std::function<bool(const Eigen::Vector3d&, const Eigen::Vector3d&)>;

Eigen::Vector3d Sideways(double yaw) { return {-std::sin(yaw), std::cos(yaw), 0.0}; }

// The candidate pairs around one seed (step 1 of the header).
void SeedCandidates(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                    const Visibility& visibility, const SegmentFreeFn& segment_free, int seed,
                    std::vector<Candidate>* out) {
  const Eigen::Vector3d s = problem.surface.points_m[seed].cast<double>();
  const Eigen::Vector3d n = problem.surface.normals[seed].cast<double>().normalized();
  const bool roof = n.z() > 0.5;
  const double base = std::atan2(n.y(), n.x());
  const int azimuths = roof ? options.roof_azimuth_samples : options.azimuth_samples;
  // Elevation of the direction seed -> camera: the camera's ray to the seed lies in pitch +- half.
  const double vfov = 2.0 * std::atan(0.5 * problem.camera.height_px / problem.camera.fy);
  const double half = 0.5 * options.elevation_share * vfov;
  const double cos_max_incidence = std::cos(options.max_incidence_angle_rad);
  auto lerp = [](double lo, double hi, int i, int count) { return count == 1 ? 0.5 * (lo + hi) : lo + (hi - lo) * i / (count - 1); };
  for (int ia = 0; ia < azimuths; ++ia) {
    const double az = roof ? 2.0 * M_PI * ia / azimuths
                           : base + lerp(-options.azimuth_half_span_rad, options.azimuth_half_span_rad, ia, azimuths);
    for (int ie = 0; ie < options.elevation_samples; ++ie) {
      const double el = lerp(-problem.camera_pitch_rad - half, -problem.camera_pitch_rad + half, ie, options.elevation_samples);
      const Eigen::Vector3d u(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      if (u.dot(n) < cos_max_incidence) continue;
      for (double d : options.view_distances_m) {
        Pose4 mid;
        mid.position_m = s + d * u;
        mid.yaw_rad = NormalizeAngle(az + M_PI);
        if (!visibility.Admissible(mid.position_m) || (problem.taken && problem.taken(mid))) continue;
        const double baseline =
            std::max(2.3 * d * std::tan(0.5 * options.min_triangulation_angle_rad), options.min_pair_baseline_m);
        const Eigen::Vector3d side = 0.5 * baseline * Sideways(mid.yaw_rad);
        Candidate c;
        c.mid = mid;
        c.a = mid.position_m - side;
        c.b = mid.position_m + side;
        if (!visibility.Admissible(c.a) || !visibility.Admissible(c.b) || !segment_free(c.a, c.b)) continue;
        out->push_back(std::move(c));
      }
    }
  }
}

// Trapezoidal stop-to-stop profile: distance covered after t of a segment of length L.
struct Profile {
  double L = 0, v = 1, a = 1, t_acc = 0, t_total = 0;
  Profile(double length, double v_max, double a_max) : L(length), v(v_max), a(a_max) {
    if (L <= v * v / a) {  // triangle
      v = std::sqrt(L * a);
      t_acc = v / a;
      t_total = 2 * t_acc;
    } else {
      t_acc = v / a;
      t_total = 2 * t_acc + (L - v * v / a) / v;
    }
    if (L <= 0) t_acc = t_total = 0, v = 0;
  }
  // Distance and speed at t in [0, t_total].
  void At(double t, double* s, double* speed) const {
    t = std::clamp(t, 0.0, t_total);
    if (t < t_acc) {
      *s = 0.5 * a * t * t, *speed = a * t;
    } else if (t > t_total - t_acc) {
      const double r = t_total - t;
      *s = L - 0.5 * a * r * r, *speed = a * r;
    } else {
      *s = 0.5 * a * t_acc * t_acc + v * (t - t_acc), *speed = v;
    }
  }
};

struct Vertex {
  Eigen::Vector3d p;
  double yaw;
};

// Times the polyline (stop at every vertex; yaw turns at a constant rate over each segment).
void TimePolyline(const std::vector<Vertex>& vs, const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                  OfflinePlan* plan) {
  const double v_max = options.speed_share * problem.v_max_mps;
  const double dt = options.sample_period_s;
  plan->sample_period_s = dt;
  double t = 0.0;       // time at the current segment's start
  double next = 0.0;    // the next sample's time
  plan->path_length_m = 0.0;
  auto emit = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& v, double yaw) {
    plan->positions_m.push_back(p);
    plan->velocities_mps.push_back(v);
    plan->yaws_rad.push_back(yaw);
  };
  for (size_t k = 0; k + 1 < vs.size(); ++k) {
    const Eigen::Vector3d d = vs[k + 1].p - vs[k].p;
    const double L = d.norm();
    const double dyaw = NormalizeAngle(vs[k + 1].yaw - vs[k].yaw);
    const Profile prof(L, v_max, problem.a_max_mps2);
    const double T = std::max({prof.t_total, std::abs(dyaw) / (0.9 * problem.yaw_rate_radps), 1e-3});
    const double scale = prof.t_total > 0 ? prof.t_total / T : 0.0;  // time scaling keeps v and a within limits
    const Eigen::Vector3d dir = L > 1e-9 ? Eigen::Vector3d(d / L) : Eigen::Vector3d::Zero();
    for (; next < t + T - 1e-9; next += dt) {
      double s = 0, speed = 0;
      prof.At((next - t) * scale, &s, &speed);
      emit(vs[k].p + dir * s, dir * speed * scale, vs[k].yaw + dyaw * (next - t) / T);
    }
    t += T;
    plan->path_length_m += L;
  }
  emit(vs.back().p, Eigen::Vector3d::Zero(), vs.back().yaw);  // at rest at the end
  plan->duration_s = dt * (plan->positions_m.size() - 1);
  for (double& y : plan->yaws_rad) y = NormalizeAngle(y);
}

// The voxels a drone can reach from `from` (6-connected through traversable
// voxels): a view elsewhere (inside the building, in a closed courtyard) is
// no view.
std::vector<uint8_t> ReachableVoxels(const VoxelMap& map, const PathFinder& paths, const Eigen::Vector3d& from) {
  const Eigen::Vector3i dims = map.dims_vox();
  std::vector<uint8_t> seen(static_cast<size_t>(dims.prod()), 0);
  const Eigen::Vector3i start = map.VoxelIndex(from);
  if (!map.InMap(start)) return seen;
  std::vector<int64_t> stack = {map.LinearIndex(start)};
  seen[stack.back()] = 1;
  const Eigen::Vector3i steps[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  while (!stack.empty()) {
    const Eigen::Vector3i v = map.FromLinear(stack.back());
    stack.pop_back();
    for (const Eigen::Vector3i& d : steps) {
      const Eigen::Vector3i u = v + d;
      if (!map.InMap(u)) continue;
      const int64_t i = map.LinearIndex(u);
      if (seen[i] || !paths.Traversable(map.VoxelCenter(u))) continue;
      seen[i] = 1;
      stack.push_back(i);
    }
  }
  return seen;
}

// Steps 1-3 of the header: the candidates around the target samples, what
// each pair covers, and the greedy set cover with redundant picks dropped.
struct CoverChoice {
  std::vector<Candidate> candidates;
  std::vector<int> chosen, gains;  // picked candidates in greedy order, and what each added
  std::vector<uint8_t> coverable;  // per sample: some candidate covers it
  int candidate_count = 0, coverable_count = 0;
};

absl::StatusOr<CoverChoice> ChooseByCover(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                          const Visibility& visibility, const SegmentFreeFn& segment_free,
                                          const StopCondition& stop, Clock::time_point t0) {
  auto log = [&](const std::string& line) {
    if (options.log) options.log(line);
  };
  const int n = static_cast<int>(problem.surface.size());
  auto is_target = [&](int i) { return problem.target.empty() || problem.target[i] != 0; };
  int target_samples = 0;
  for (int i = 0; i < n; ++i) target_samples += is_target(i);
  CoverChoice out;
  // 1. Candidates around the seeds (target samples only), deduplicated.
  std::vector<int> seeds;
  {
    absl::flat_hash_set<int64_t> taken;
    for (int i = 0; i < n; ++i) {
      if (is_target(i) && taken.insert(CellKey(problem.surface.points_m[i].cast<double>(), options.seed_spacing_m)).second) {
        seeds.push_back(i);
      }
    }
  }
  std::vector<std::vector<Candidate>> per_seed(seeds.size());
  internal::ParallelFor(static_cast<int>(seeds.size()), options.threads, [&](int k) {
    if (!stop.ShouldStop()) SeedCandidates(problem, options, visibility, segment_free, seeds[k], &per_seed[k]);
  });
  if (absl::Status s = stop.Check("offline planning (candidate views)"); !s.ok()) return s;
  std::vector<Candidate>& candidates = out.candidates;
  {
    absl::flat_hash_set<std::pair<int64_t, int>> taken;
    for (auto& list : per_seed) {
      for (Candidate& c : list) {
        const int yaw_bin = static_cast<int>(std::floor((c.mid.yaw_rad + M_PI) / (15.0 * M_PI / 180.0)));
        if (taken.insert({CellKey(c.mid.position_m, 0.4), yaw_bin}).second) candidates.push_back(std::move(c));
      }
    }
  }
  for (const CoverView& view : problem.preferred) {
    Candidate c;
    c.mid = view.pose;
    c.a = view.pair_start_m;
    c.b = view.pair_end_m;
    c.weight = problem.preferred_weight;
    if (!visibility.Admissible(c.mid.position_m) || !visibility.Admissible(c.a) || !visibility.Admissible(c.b) ||
        (problem.taken && problem.taken(c.mid)) || !segment_free(c.a, c.b)) {
      continue;
    }
    candidates.push_back(std::move(c));
  }
  out.candidate_count = static_cast<int>(candidates.size());
  log(absl::StrFormat("offline: %d surface samples (%d to cover), %zu seeds, %d admissible candidate views", n,
                      target_samples, seeds.size(), out.candidate_count));
  if (candidates.empty()) return absl::FailedPreconditionError("no admissible candidate view (bounds, clearance)");

  // 2. What each pair covers.
  internal::ParallelFor(static_cast<int>(candidates.size()), options.threads, [&](int k) {
    if (stop.ShouldStop()) return;
    Candidate& c = candidates[k];
    Pose4 a = c.mid, b = c.mid;
    a.position_m = c.a;
    b.position_m = c.b;
    std::vector<int> all = visibility.PairCovers(a, b);
    for (int i : all) {
      if (is_target(i)) c.covers.push_back(i);
    }
  });
  if (absl::Status s = stop.Check("offline planning (visibility)"); !s.ok()) return s;
  std::vector<uint8_t>& coverable = out.coverable;
  coverable.assign(n, 0);
  for (const Candidate& c : candidates) {
    for (int i : c.covers) coverable[i] = 1;
  }
  out.coverable_count = static_cast<int>(std::count(coverable.begin(), coverable.end(), 1));
  log(absl::StrFormat("offline: visibility done, %d of %d target samples coverable (%.1f s)", out.coverable_count,
                      target_samples, SecondsSince(t0)));

  // 3. Lazy greedy set cover, then drop redundant picks.
  std::vector<uint8_t> covered(n, 0);
  std::vector<int>& chosen = out.chosen;
  std::vector<int>& gains = out.gains;
  {
    std::priority_queue<std::pair<double, int>> heap;  // (weighted gain, -index)
    for (int k = 0; k < static_cast<int>(candidates.size()); ++k) {
      heap.push({candidates[k].weight * static_cast<double>(candidates[k].covers.size()), -k});
    }
    while (!heap.empty()) {
      auto [stale, neg] = heap.top();
      heap.pop();
      const int k = -neg;
      int gain = 0;
      for (int i : candidates[k].covers) gain += !covered[i];
      if (gain < options.min_gain) continue;
      const double key = candidates[k].weight * gain;
      if (!heap.empty() && key < heap.top().first) {
        heap.push({key, neg});
        continue;
      }
      chosen.push_back(k);
      gains.push_back(gain);
      for (int i : candidates[k].covers) covered[i] = 1;
    }
    std::vector<int> count(n, 0);
    for (int k : chosen) {
      for (int i : candidates[k].covers) ++count[i];
    }
    std::vector<uint8_t> keep(chosen.size(), 1);
    for (int c = static_cast<int>(chosen.size()) - 1; c >= 0; --c) {
      const auto& covers = candidates[chosen[c]].covers;
      if (std::all_of(covers.begin(), covers.end(), [&](int i) { return count[i] >= 2; })) {
        keep[c] = 0;
        for (int i : covers) --count[i];
      }
    }
    std::vector<int> kept, kept_gains;
    for (size_t c = 0; c < chosen.size(); ++c) {
      if (keep[c]) kept.push_back(chosen[c]), kept_gains.push_back(gains[c]);
    }
    log(absl::StrFormat("offline: set cover picked %zu views, %zu after dropping redundant ones (%.1f s)",
                        chosen.size(), kept.size(), SecondsSince(t0)));
    chosen = std::move(kept);
    gains = std::move(kept_gains);
  }
  return out;
}

}  // namespace

absl::Status OfflinePlannerOptions::Validate() const {
  if (!(min_pair_baseline_m >= 0 && min_pair_baseline_m <= 5.0)) {
    return absl::InvalidArgumentError("min_pair_baseline_m: must be in [0, 5]");
  }
  if (!(seed_spacing_m > 0.05)) return absl::InvalidArgumentError("seed_spacing_m: must be > 0.05");
  if (view_distances_m.empty()) return absl::InvalidArgumentError("view_distances_m: empty");
  for (double d : view_distances_m) {
    if (!(d > 0 && d < 100)) return absl::InvalidArgumentError("view_distances_m: each in (0, 100)");
  }
  if (azimuth_samples < 1 || roof_azimuth_samples < 1 || elevation_samples < 1) {
    return absl::InvalidArgumentError("azimuth_samples, roof_azimuth_samples, elevation_samples: must be >= 1");
  }
  if (!(elevation_share > 0 && elevation_share <= 1)) return absl::InvalidArgumentError("elevation_share: in (0, 1]");
  if (!(min_triangulation_angle_rad > 0 && min_triangulation_angle_rad < M_PI / 2)) {
    return absl::InvalidArgumentError("min_triangulation_angle_rad: in (0, pi/2)");
  }
  if (!(max_incidence_angle_rad > 0 && max_incidence_angle_rad < M_PI / 2)) {
    return absl::InvalidArgumentError("max_incidence_angle_rad: in (0, pi/2)");
  }
  if (!(range_share > 0 && range_share <= 1)) return absl::InvalidArgumentError("range_share: in (0, 1]");
  if (!(clearance_m >= 0) || !(bounds_margin_m >= 0) || !(occlusion_tolerance_m >= 0)) {
    return absl::InvalidArgumentError("clearance_m, bounds_margin_m, occlusion_tolerance_m: must be >= 0");
  }
  if (min_gain < 1) return absl::InvalidArgumentError("min_gain: must be >= 1");
  if (refine_rounds < 0 || refine_max_loss < 0) return absl::InvalidArgumentError("refine_rounds, refine_max_loss: must be >= 0");
  if (refine_proposals < 1) return absl::InvalidArgumentError("refine_proposals: must be >= 1");
  if (!(refine_min_saving_m >= 0) || !(refine_blocked_factor >= 1)) {
    return absl::InvalidArgumentError("refine_min_saving_m: must be >= 0; refine_blocked_factor: must be >= 1");
  }
  for (double share : prune_gain_shares) {
    if (!(share > 0 && share < 1)) return absl::InvalidArgumentError("prune_gain_shares: each in (0, 1)");
  }
  if (!(coverage_tolerance >= 0 && coverage_tolerance < 1)) return absl::InvalidArgumentError("coverage_tolerance: in [0, 1)");
  if (!(capture_period_s > 0)) return absl::InvalidArgumentError("capture_period_s: must be > 0");
  if (!(speed_share > 0 && speed_share <= 1)) return absl::InvalidArgumentError("speed_share: in (0, 1]");
  if (!(sample_period_s >= 0.01 && sample_period_s <= 1)) return absl::InvalidArgumentError("sample_period_s: in [0.01, 1]");
  if (threads < 1) return absl::InvalidArgumentError("threads: must be >= 1");
  if (absl::Status s = path.Validate(); !s.ok()) return absl::InvalidArgumentError(absl::StrCat("path: ", s.message()));
  if (absl::Status s = tour.Validate(); !s.ok()) return absl::InvalidArgumentError(absl::StrCat("tour: ", s.message()));
  return absl::OkStatus();
}

OfflinePlanProblem ProblemFromConfig(const v1::MissionConfig& config) {
  OfflinePlanProblem p;
  p.camera = PinholeCamera::FromProto(config.capture_camera());
  p.camera_pitch_rad = config.capture_camera().pitch_rad();
  p.v_max_mps = config.limits().max_velocity_mps();
  p.a_max_mps2 = config.limits().max_acceleration_mps2();
  p.yaw_rate_radps = config.limits().max_yaw_rate_radps();
  p.flight_bounds_m = FromProto(config.flight_bounds());
  p.min_z_m = config.ground_height_m() + config.min_height_m();
  return p;
}

PointCloud3f ThinSurface(const PointCloud3f& cloud, double spacing_m) {
  PointCloud3f out;
  absl::flat_hash_set<int64_t> taken;
  for (size_t i = 0; i < cloud.size(); ++i) {
    if (!taken.insert(CellKey(cloud.points_m[i].cast<double>(), spacing_m)).second) continue;
    out.points_m.push_back(cloud.points_m[i]);
    if (cloud.has_normals()) out.normals.push_back(cloud.normals[i]);
  }
  return out;
}

absl::StatusOr<SurfaceCover> CoverSurface(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                          const StopCondition& stop) {
  const auto t0 = Clock::now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (problem.map == nullptr || problem.esdf == nullptr) return absl::InvalidArgumentError("map, esdf: required");
  if (problem.surface.normals.size() != problem.surface.size()) {
    return absl::InvalidArgumentError("surface: every sample needs a normal");
  }
  if (!problem.target.empty() && problem.target.size() != problem.surface.size()) {
    return absl::InvalidArgumentError("target: one flag per surface sample");
  }
  SurfaceCover out;
  out.coverable.assign(problem.surface.size(), 0);
  if (problem.surface.empty()) return out;
  PathOptions path_options = options.path;
  path_options.unknown_is_free = true;
  path_options.known_free_radius_m = 0.0;
  path_options.forbidden = problem.forbidden;
  const PathFinder paths(problem.map, problem.esdf, path_options);
  const SegmentFreeFn segment_free = [&paths](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return paths.SegmentFree(a, b);
  };
  const Visibility visibility(problem, options);
  absl::StatusOr<CoverChoice> choice = ChooseByCover(problem, options, visibility, segment_free, stop, t0);
  if (!choice.ok()) {
    if (absl::IsFailedPrecondition(choice.status())) return out;  // no admissible candidate
    return choice.status();
  }
  out.candidates = choice->candidate_count;
  out.coverable = std::move(choice->coverable);
  std::vector<uint8_t> claimed(problem.surface.size(), 0);
  for (int k : choice->chosen) {
    const Candidate& c = choice->candidates[k];
    CoverView view;
    view.pose = c.mid;
    view.pair_start_m = c.a;
    view.pair_end_m = c.b;
    for (int i : c.covers) {
      if (!claimed[i]) view.samples.push_back(i), claimed[i] = 1;
    }
    if (!view.samples.empty()) out.views.push_back(std::move(view));
  }
  return out;
}

std::vector<uint8_t> CoveredByViews(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                    const std::vector<Pose4>& views) {
  const Visibility visibility(problem, options);
  const int n = static_cast<int>(problem.surface.size());
  const double cos_min_angle = std::cos(options.min_triangulation_angle_rad);
  std::vector<Eigen::Isometry3d> T(views.size());
  for (size_t k = 0; k < views.size(); ++k) T[k] = CameraPoseInWorld(views[k], problem.camera_pitch_rad).inverse();
  std::vector<uint8_t> covered(n, 0);
  internal::ParallelFor(n, options.threads, [&](int i) {
    const Eigen::Vector3d s = problem.surface.points_m[i].cast<double>();
    std::vector<Eigen::Vector3d> dirs;
    for (size_t k = 0; k < views.size() && !covered[i]; ++k) {
      if ((views[k].position_m - s).norm() > problem.camera.max_range_m) continue;
      if (!visibility.Sees(views[k], T[k], i)) continue;
      const Eigen::Vector3d r = (views[k].position_m - s).normalized();
      for (const Eigen::Vector3d& d : dirs) {
        if (d.dot(r) <= cos_min_angle) covered[i] = 1;
      }
      if (dirs.size() < 16) dirs.push_back(r);
    }
  });
  return covered;
}

std::vector<uint8_t> ViewsSeeing(const OfflinePlanProblem& problem, const OfflinePlannerOptions& options,
                                 const std::vector<Pose4>& views) {
  const Visibility visibility(problem, options);
  const int n = static_cast<int>(problem.surface.size());
  std::vector<Eigen::Isometry3d> T(views.size());
  for (size_t k = 0; k < views.size(); ++k) T[k] = CameraPoseInWorld(views[k], problem.camera_pitch_rad).inverse();
  std::vector<uint8_t> count(n, 0);
  internal::ParallelFor(n, options.threads, [&](int i) {
    const Eigen::Vector3d s = problem.surface.points_m[i].cast<double>();
    for (size_t k = 0; k < views.size() && count[i] < 255; ++k) {
      if ((views[k].position_m - s).norm() > problem.camera.max_range_m) continue;
      if (visibility.Sees(views[k], T[k], i)) ++count[i];
    }
  });
  return count;
}

absl::StatusOr<OfflinePlan> PlanOfflineCoverage(const OfflinePlanProblem& problem,
                                                const OfflinePlannerOptions& options, const StopCondition& stop) {
  const auto t0 = Clock::now();
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (problem.map == nullptr || problem.esdf == nullptr) return absl::InvalidArgumentError("map, esdf: required");
  if (problem.surface.empty()) return absl::InvalidArgumentError("surface: no samples");
  if (problem.surface.normals.size() != problem.surface.size()) {
    return absl::InvalidArgumentError("surface: every sample needs a normal");
  }
  if (!problem.target.empty() && problem.target.size() != problem.surface.size()) {
    return absl::InvalidArgumentError("target: one flag per surface sample");
  }
  if (!problem.flight_bounds_m.contains(problem.start.position_m)) {
    return absl::InvalidArgumentError("start: outside the flight bounds");
  }
  if (!(problem.v_max_mps > 0 && problem.a_max_mps2 > 0 && problem.yaw_rate_radps > 0)) {
    return absl::InvalidArgumentError("limits: v_max, a_max and the yaw rate must be > 0");
  }
  auto log = [&](const std::string& line) {
    if (options.log) options.log(line);
  };
  const int n = static_cast<int>(problem.surface.size());
  auto is_target = [&](int i) { return problem.target.empty() || problem.target[i] != 0; };
  OfflinePlan plan;
  plan.surface_samples = n;
  for (int i = 0; i < n; ++i) plan.target_samples += is_target(i);

  PathOptions path_options = options.path;
  path_options.unknown_is_free = true;
  path_options.known_free_radius_m = 0.0;
  const PathFinder paths(problem.map, problem.esdf, path_options);
  const SegmentFreeFn segment_free = [&paths](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return paths.SegmentFree(a, b);
  };
  // Where the drone can get to: from above the start (the take-off climbs there).
  Pose4 takeoff = problem.start;
  takeoff.position_m.z() = std::clamp(problem.takeoff_height_m > 0 ? problem.takeoff_height_m : problem.min_z_m + 1.0,
                                      problem.min_z_m + 0.5, problem.flight_bounds_m.max().z() - options.bounds_margin_m);
  if (!paths.Traversable(takeoff.position_m)) {
    return absl::InvalidArgumentError("start: the point above it is not free (too close to the building?)");
  }
  const std::vector<uint8_t> reachable = ReachableVoxels(*problem.map, paths, takeoff.position_m);
  const Visibility visibility(problem, options, [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3i v = problem.map->VoxelIndex(p);
    return problem.map->InMap(v) && reachable[problem.map->LinearIndex(v)] != 0;
  });

  absl::StatusOr<CoverChoice> choice = ChooseByCover(problem, options, visibility, segment_free, stop, t0);
  if (!choice.ok()) return choice.status();
  std::vector<Candidate>& candidates = choice->candidates;
  std::vector<int>& chosen = choice->chosen;
  std::vector<int>& gains = choice->gains;
  plan.candidates = choice->candidate_count;
  plan.coverable_samples = choice->coverable_count;

  // Where the tour starts: above the start (the take-off climbs there).
  GlobalTourOptions tour_options = options.tour;
  tour_options.consistency_cost = false;
  tour_options.v_max_mps = problem.v_max_mps;
  tour_options.threads = options.threads;

  // The views in the order of a tour from above the start.
  auto toured = [&](const std::vector<int>& views) -> absl::StatusOr<std::vector<int>> {
    std::vector<Pose4> nodes;
    for (int k : views) nodes.push_back(candidates[k].mid);
    auto tour = PlanGlobalTour(takeoff, Eigen::Vector3d::Zero(), nodes, paths, tour_options, stop);
    if (!tour.ok()) return tour.status();
    std::vector<int> out;
    for (int idx : tour->order) out.push_back(views[idx]);
    return out;
  };

  // 3b. The tail by cost: one at a time, the candidate with the most newly
  // covered samples per metre of detour (its cheapest insertion into the tour
  // `seq`, straight lines) joins it, while it brings at least
  // tail_share_per_m of the target per metre. Returns how many joined.
  auto insert_by_gain = [&](std::vector<int>* seq) -> absl::StatusOr<int> {
    std::vector<uint8_t> covered(n, 0), in_plan(candidates.size(), 0);
    std::vector<Eigen::Vector3d> at_m = {takeoff.position_m};
    for (int k : *seq) {
      in_plan[k] = 1;
      at_m.push_back(candidates[k].mid.position_m);
      for (int i : candidates[k].covers) covered[i] = 1;
    }
    const double per_m = options.tail_share_per_m * plan.target_samples;
    int added = 0;
    for (;;) {
      if (absl::Status s = stop.Check("offline planning (tail)"); !s.ok()) return s;
      int best = -1;
      size_t best_at = 0;
      double best_ratio = 0.0;
      for (size_t k = 0; k < candidates.size(); ++k) {
        if (in_plan[k]) continue;
        int gain = 0;
        for (int i : candidates[k].covers) gain += !covered[i];
        if (gain < options.min_gain) continue;
        const Eigen::Vector3d& p = candidates[k].mid.position_m;
        double detour = (p - at_m.back()).norm();  // appended at the end
        size_t at = at_m.size();
        for (size_t j = 0; j + 1 < at_m.size(); ++j) {
          const double d = (p - at_m[j]).norm() + (p - at_m[j + 1]).norm() - (at_m[j + 1] - at_m[j]).norm();
          if (d < detour) detour = d, at = j + 1;
        }
        const double ratio = gain / (detour + options.tail_detour_offset_m);
        if (ratio > best_ratio) best_ratio = ratio, best = static_cast<int>(k), best_at = at;
      }
      if (best < 0 || best_ratio < per_m) break;
      in_plan[best] = 1;
      seq->insert(seq->begin() + static_cast<std::ptrdiff_t>(best_at - 1), best);
      at_m.insert(at_m.begin() + static_cast<std::ptrdiff_t>(best_at), candidates[best].mid.position_m);
      for (int i : candidates[best].covers) covered[i] = 1;
      ++added;
    }
    return added;
  };

  // 3c. Views moved onto the tour's way: along the tour `seq`, each view in
  // turn is dropped, or swapped for the candidate at the least detour between
  // its neighbours in the tour, when that saves refine_min_saving_m of
  // detour and keeps the coverage. Kept by the flown model (refine_flown:
  // the images along the straight legs, FlownCoverage; the swaps tried are
  // the refine_proposals least detours among the candidates that cover all
  // but refine_max_loss of the samples only the view covers), or else by the
  // views' own pairs (all but refine_max_loss of those samples; a view is
  // dropped when no more depend on it). Returns how many views changed.
  std::vector<int> target_list;
  for (int i = 0; i < n; ++i) {
    if (is_target(i)) target_list.push_back(i);
  }
  auto refine = [&](std::vector<int>* seq, double* saved_m) -> absl::StatusOr<int> {
    std::vector<int> count(n, 0);
    std::vector<uint8_t> in_plan(candidates.size(), 0);
    for (int k : *seq) {
      in_plan[k] = 1;
      for (int i : candidates[k].covers) ++count[i];
    }
    // A leg's cost: its length when straight and free, else a longer way round.
    auto leg = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
      const double d = (b - a).norm();
      return paths.SegmentFree(a, b) ? d : options.refine_blocked_factor * d;
    };
    auto pose_before = [&](size_t j) { return j == 0 ? takeoff : candidates[(*seq)[j - 1]].mid; };
    auto along = [&](const FlownCoverage& model, const Pose4& from, int k) {
      return model.Along(from, candidates[k].mid, candidates[k].a, candidates[k].b);
    };
    std::optional<FlownCoverage> model;
    std::vector<int> leg_ids;  // per position in seq, the leg that ends there
    int next_id = 0;
    if (options.refine_flown) {
      model.emplace(visibility, problem, target_list, problem.v_max_mps * options.capture_period_s,
                    options.min_triangulation_angle_rad);
      std::vector<FlownCoverage::Leg> legs(seq->size());
      internal::ParallelFor(static_cast<int>(seq->size()), options.threads,
                            [&](int j) { legs[j] = along(*model, pose_before(j), (*seq)[j]); });
      for (auto& l : legs) {
        leg_ids.push_back(next_id);
        model->Add(next_id++, std::move(l));
      }
    }
    // Under the flown model a change may lose samples at the rate a tail view must bring them.
    const double loss_per_m = options.tail_share_per_m * plan.target_samples;
    std::vector<int> stamp(n, -1);
    int changed = 0;
    for (size_t j = 0; j < seq->size();) {
      if (absl::Status s = stop.Check("offline planning (refinement)"); !s.ok()) return s;
      const Pose4 prev_pose = pose_before(j);
      const Eigen::Vector3d prev = prev_pose.position_m;
      const bool has_next = j + 1 < seq->size();
      const Eigen::Vector3d next = has_next ? candidates[(*seq)[j + 1]].mid.position_m : Eigen::Vector3d::Zero();
      const double bridge = has_next ? leg(prev, next) : 0.0;
      auto detour = [&](const Eigen::Vector3d& p) { return leg(prev, p) + (has_next ? leg(p, next) - bridge : 0.0); };
      const int v = (*seq)[j];
      const double current = detour(candidates[v].mid.position_m);
      std::vector<int> removed = {model ? leg_ids[j] : -1};
      if (model && has_next) removed.push_back(leg_ids[j + 1]);
      auto drop = [&](std::optional<FlownCoverage::Leg> bridge_leg) {
        for (int i : candidates[v].covers) --count[i];
        in_plan[v] = 0;
        if (model) {
          for (int id : removed) model->Remove(id);
          if (bridge_leg) {
            leg_ids[j + 1] = next_id;
            model->Add(next_id++, std::move(*bridge_leg));
          }
          leg_ids.erase(leg_ids.begin() + static_cast<std::ptrdiff_t>(j));
        }
        seq->erase(seq->begin() + static_cast<std::ptrdiff_t>(j));
        ++changed;
        *saved_m += current;
      };
      const int mark = static_cast<int>(j);
      int unique = 0;
      for (int i : candidates[v].covers) {
        if (count[i] == 1) stamp[i] = mark, ++unique;
      }
      auto unstamp = [&] {
        for (int i : candidates[v].covers) stamp[i] = -1;
      };
      if (current >= options.refine_min_saving_m) {
        if (model) {
          std::optional<FlownCoverage::Leg> bridge_leg;
          if (has_next) bridge_leg = along(*model, prev_pose, (*seq)[j + 1]);
          std::vector<const FlownCoverage::Leg*> added;
          if (bridge_leg) added.push_back(&*bridge_leg);
          if (model->Change(removed, added) + loss_per_m * current >= 0) {
            unstamp();
            drop(std::move(bridge_leg));
            continue;
          }
        } else if (unique <= options.refine_max_loss) {
          unstamp();
          drop(std::nullopt);
          continue;
        }
      }
      // The swaps worth trying, least detour first.
      std::vector<std::pair<double, int>> proposals;
      const double limit = current - options.refine_min_saving_m;
      for (size_t k = 0; k < candidates.size(); ++k) {
        if (in_plan[k]) continue;
        const Eigen::Vector3d& p = candidates[k].mid.position_m;
        // Straight lines bound every leg from below.
        if ((p - prev).norm() + (has_next ? (next - p).norm() - bridge : 0.0) >= limit) continue;
        int hits = 0;
        for (int i : candidates[k].covers) hits += stamp[i] == mark;
        if (unique - hits > options.refine_max_loss) continue;
        const double cost = detour(p);
        if (cost < limit) proposals.push_back({cost, static_cast<int>(k)});
      }
      unstamp();
      std::sort(proposals.begin(), proposals.end());
      if (!model && proposals.size() > 1) proposals.resize(1);
      if (model && static_cast<int>(proposals.size()) > options.refine_proposals) {
        proposals.resize(options.refine_proposals);
      }
      // Under the flown model: the first (least detour) that keeps the coverage.
      std::vector<FlownCoverage::Leg> to(proposals.size()), from(proposals.size());
      std::vector<int> change(proposals.size(), 0);
      if (model) {
        internal::ParallelFor(static_cast<int>(proposals.size()), options.threads, [&](int q) {
          const int k = proposals[q].second;
          to[q] = along(*model, prev_pose, k);
          if (has_next) from[q] = along(*model, candidates[k].mid, (*seq)[j + 1]);
          std::vector<const FlownCoverage::Leg*> added = {&to[q]};
          if (has_next) added.push_back(&from[q]);
          change[q] = model->Change(removed, added);
        });
      }
      for (size_t q = 0; q < proposals.size(); ++q) {
        if (change[q] + loss_per_m * (current - proposals[q].first) < 0) continue;
        const int best = proposals[q].second;
        for (int i : candidates[v].covers) --count[i];
        for (int i : candidates[best].covers) ++count[i];
        in_plan[v] = 0;
        in_plan[best] = 1;
        (*seq)[j] = best;
        if (model) {
          for (int id : removed) model->Remove(id);
          leg_ids[j] = next_id;
          model->Add(next_id++, std::move(to[q]));
          if (has_next) {
            leg_ids[j + 1] = next_id;
            model->Add(next_id++, std::move(from[q]));
          }
        }
        ++changed;
        *saved_m += current - proposals[q].first;
        break;
      }
      ++j;
    }
    if (model) {
      log(absl::StrFormat("offline: flown model along the refined tour: %d of %zu target samples", model->Covered(),
                          target_list.size()));
    }
    return changed;
  };

  if (options.core_gain_share > 0 || options.refine_rounds > 0) {
    std::vector<int> start_views;
    if (options.core_gain_share > 0) {
      // The core: the views adding at least core_gain_share of the target each.
      const int core_gain = std::max(options.min_gain,
                                     static_cast<int>(std::ceil(options.core_gain_share * plan.target_samples)));
      for (size_t c = 0; c < chosen.size(); ++c) {
        if (gains[c] >= core_gain) start_views.push_back(chosen[c]);
      }
      log(absl::StrFormat("offline: %zu core views (adding >= %d samples each)", start_views.size(), core_gain));
    } else {
      start_views = chosen;
    }
    auto seq = toured(start_views);
    if (!seq.ok()) return seq.status();
    if (options.core_gain_share > 0) {
      auto added = insert_by_gain(&*seq);
      if (!added.ok()) return added.status();
      log(absl::StrFormat("offline: %d more by gain per metre of detour (%zu views)", *added, seq->size()));
    }
    for (int round = 0; round < options.refine_rounds && !seq->empty(); ++round) {
      seq = toured(*seq);
      if (!seq.ok()) return seq.status();
      double saved_m = 0.0;
      auto changed = refine(&*seq, &saved_m);
      if (!changed.ok()) return changed.status();
      int added = 0;
      if (options.core_gain_share > 0 && !options.refine_flown) {
        auto more = insert_by_gain(&*seq);
        if (!more.ok()) return more.status();
        added = *more;
      }
      log(absl::StrFormat("offline: refinement round %d: %d views moved or dropped (%.1f m of detour saved), %d joined "
                          "by gain per metre (%zu views)",
                          round + 1, *changed, saved_m, added, seq->size()));
      if (*changed == 0 && added == 0) break;
    }
    // What each view adds, in greedy order within the chosen set (the pruning below reads it).
    std::vector<uint8_t> seen(n, 0);
    std::vector<int> left = std::move(*seq);
    chosen.clear();
    gains.clear();
    while (!left.empty()) {
      size_t best = 0;
      int best_gain = -1;
      for (size_t c = 0; c < left.size(); ++c) {
        int gain = 0;
        for (int i : candidates[left[c]].covers) gain += !seen[i];
        if (gain > best_gain) best_gain = gain, best = c;
      }
      chosen.push_back(left[best]);
      gains.push_back(best_gain);
      for (int i : candidates[left[best]].covers) seen[i] = 1;
      left.erase(left.begin() + static_cast<std::ptrdiff_t>(best));
    }
  }

  // 4. The tour from above the start, the legs and the timing, for the chosen
  // views whose gain is at least `min_gain` (the tail of the greedy is often
  // captured on the way anyway, which the flown coverage model tells).
  const OfflinePlan base = plan;
  auto fly = [&](int min_gain) -> absl::StatusOr<OfflinePlan> {
    OfflinePlan out = base;
    std::vector<int> subset;
    std::vector<Pose4> nodes;
    for (size_t c = 0; c < chosen.size(); ++c) {
      if (gains[c] < min_gain) continue;
      subset.push_back(static_cast<int>(c));
      nodes.push_back(candidates[chosen[c]].mid);
    }
    auto tour = PlanGlobalTour(takeoff, Eigen::Vector3d::Zero(), nodes, paths, tour_options, stop);
    if (!tour.ok()) return tour.status();
    std::vector<Vertex> vs = {{problem.start.position_m, problem.start.yaw_rad},
                              {takeoff.position_m, problem.start.yaw_rad}};
    out.covered.assign(n, 0);
    for (int i = 0; i < n; ++i) out.covered[i] = !is_target(i);
    for (int idx : tour->order) {
      const int c_index = subset[idx];
      const Candidate& c = candidates[chosen[c_index]];
      const Eigen::Vector3d here = vs.back().p;
      const bool forward = (c.a - here).norm() <= (c.b - here).norm();
      const Eigen::Vector3d entry = forward ? c.a : c.b, exit = forward ? c.b : c.a;
      PathResult leg = paths.FindPath(here, entry, stop);
      if (absl::Status s = stop.Check("offline planning (legs)"); !s.ok()) return s;
      if (!leg.found()) {
        ++out.unreachable_legs;
        log(absl::StrFormat("offline: no path from (%.1f, %.1f, %.1f) to the view at (%.1f, %.1f, %.1f): %s; view dropped",
                            here.x(), here.y(), here.z(), entry.x(), entry.y(), entry.z(), PathStatusName(leg.status)));
        continue;
      }
      const double yaw0 = vs.back().yaw;
      // Turn over the leg in proportion to its length, to the view's yaw at the entry.
      double along = 0.0;
      for (size_t w = 1; w < leg.waypoints_m.size(); ++w) {
        along += (leg.waypoints_m[w] - leg.waypoints_m[w - 1]).norm();
        const double share = leg.length_m > 1e-9 ? along / leg.length_m : 1.0;
        vs.push_back({leg.waypoints_m[w], yaw0 + share * NormalizeAngle(c.mid.yaw_rad - yaw0)});
      }
      if (leg.waypoints_m.size() < 2) vs.push_back({entry, c.mid.yaw_rad});
      vs.back().yaw = c.mid.yaw_rad;
      vs.push_back({exit, c.mid.yaw_rad});
      OfflineView view;
      view.pose = c.mid;
      view.pair_start_m = entry;
      view.pair_end_m = exit;
      view.new_samples = gains[c_index];
      out.views.push_back(view);
      for (int i : c.covers) out.covered[i] = 1;
    }
    // Drop zero-length segments (a leg that starts where the last one ended).
    std::vector<Vertex> flown;
    for (const Vertex& v : vs) {
      if (!flown.empty() && (v.p - flown.back().p).norm() < 1e-6) {
        flown.back().yaw = v.yaw;
        continue;
      }
      flown.push_back(v);
    }
    TimePolyline(flown, problem, options, &out);
    // The flown coverage model: the images the mission's capture policy takes along the trajectory.
    std::vector<Pose4> captures;
    const int every = std::max(1, static_cast<int>(std::lround(options.capture_period_s / out.sample_period_s)));
    for (size_t k = 0; k < out.positions_m.size(); k += every) {
      Pose4 p;
      p.position_m = out.positions_m[k];
      p.yaw_rad = out.yaws_rad[k];
      if (!captures.empty() && (p.position_m - captures.back().position_m).norm() < 0.05 &&
          std::abs(NormalizeAngle(p.yaw_rad - captures.back().yaw_rad)) < 2.0 * M_PI / 180.0) {
        continue;  // not moved: the capture policy takes no duplicate
      }
      captures.push_back(p);
    }
    const std::vector<uint8_t> by_images = CoveredByViews(problem, options, captures);
    out.covered_samples = out.flown_covered_samples = 0;
    out.flown_covered.assign(n, 0);
    for (int i = 0; i < n; ++i) {
      out.flown_covered[i] = !is_target(i) || by_images[i] != 0;
      if (!is_target(i)) continue;
      out.covered_samples += out.covered[i] != 0;
      out.flown_covered_samples += by_images[i] != 0;
    }
    return out;
  };
  // The shortest flight whose flown coverage stays within the tolerance of the full cover's.
  std::vector<int> thresholds = {options.min_gain};
  for (double share : options.prune_gain_shares) {
    const int g = static_cast<int>(std::ceil(share * plan.target_samples));
    if (g > thresholds.back()) thresholds.push_back(g);
  }
  std::optional<OfflinePlan> best;
  int full_flown = 0;
  for (int g : thresholds) {
    auto flown = fly(g);
    if (!flown.ok()) return flown.status();
    if (g == options.min_gain) full_flown = flown->flown_covered_samples;
    const bool within = flown->flown_covered_samples >= full_flown - options.coverage_tolerance * plan.target_samples;
    log(absl::StrFormat("offline: views adding >= %d samples: %zu views, %.1f m, flown coverage %.1f %% of the target%s",
                        g, flown->views.size(), flown->path_length_m,
                        plan.target_samples ? 100.0 * flown->flown_covered_samples / plan.target_samples : 0.0,
                        within ? "" : " (below the tolerance)"));
    if (within && (!best || flown->path_length_m < best->path_length_m)) best = std::move(*flown);
  }
  plan = std::move(*best);
  plan.planning_s = SecondsSince(t0);
  log(absl::StrFormat("offline: %zu views, %.1f m, %.0f s of flight, %d of %d target samples covered by the views "
                      "(%.1f %%), %.1f %% by the images along the flight; %d unreachable legs; planned in %.1f s",
                      plan.views.size(), plan.path_length_m, plan.duration_s, plan.covered_samples, plan.target_samples,
                      plan.target_samples ? 100.0 * plan.covered_samples / plan.target_samples : 0.0,
                      plan.target_samples ? 100.0 * plan.flown_covered_samples / plan.target_samples : 0.0,
                      plan.unreachable_legs, plan.planning_s));
  return plan;
}

void ToProto(const OfflinePlan& plan, const OfflinePlanProblem& problem, v1::CoveragePlan* out) {
  out->set_format_version(1);
  *out->mutable_start() = predrecon::ToProto(problem.start);
  out->clear_views();
  for (const OfflineView& v : plan.views) {
    v1::PlannedView* pv = out->add_views();
    *pv->mutable_pose() = predrecon::ToProto(v.pose);
    predrecon::ToProto(v.pair_start_m, pv->mutable_pair_start_m());
    predrecon::ToProto(v.pair_end_m, pv->mutable_pair_end_m());
    pv->set_new_samples(v.new_samples);
  }
  v1::Trajectory* t = out->mutable_trajectory();
  t->Clear();
  t->set_start_time_s(0.0);
  t->set_duration_s(plan.duration_s);
  t->set_sample_period_s(plan.sample_period_s);
  for (size_t k = 0; k < plan.positions_m.size(); ++k) {
    for (int d = 0; d < 3; ++d) {
      t->add_sample_positions_m(plan.positions_m[k][d]);
      t->add_sample_velocities_mps(plan.velocities_mps[k][d]);
    }
    t->add_sample_yaws_rad(plan.yaws_rad[k]);
  }
  v1::CoveragePlanStats* s = out->mutable_stats();
  s->set_surface_samples(plan.surface_samples);
  s->set_target_samples(plan.target_samples);
  s->set_coverable_samples(plan.coverable_samples);
  s->set_covered_samples(plan.covered_samples);
  s->set_flown_covered_samples(plan.flown_covered_samples);
  s->set_candidates(plan.candidates);
  s->set_path_length_m(plan.path_length_m);
  s->set_duration_s(plan.duration_s);
  s->set_planning_s(plan.planning_s);
  s->set_unreachable_legs(plan.unreachable_legs);
}

}  // namespace predrecon::planner
