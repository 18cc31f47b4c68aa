// predrecon-bench-planner: per-stage latency of the hierarchical planner on
// planning requests made by flying the simulator (docs/benchmarks.md,
// "Planner latency").
//
// The drone flies a rectangle 7 m outside the scene's bounds, 4 m up, facing
// the building, integrating a 640 x 480 depth frame every `spacing_m`; after
// a warm-up stretch it sends a planning request every `frames_per_request`
// frames, for the same drone: the map as a snapshot (encoded here, decoded
// and timed as the gRPC service does), the pose, and as M_P a sample of the
// ground-truth exterior surface (an oracle SPM; a new sample every
// `predict_every` requests, as the mission predicts more often than it plans).
// Every request goes to two planners in turn, on the same input and under the
// same load: one without the per-drone cache (every request from scratch) and
// one with it. Per stage, p50 and p95 over the requests.
//
//   predrecon-bench-planner [--scene=palace] [--requests=20] [--markdown=FILE]
#include <algorithm>
#include <ctime>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_format.h"
#include "core/cli.h"
#include "core/depth_integrator.h"
#include "core/mission_config.h"
#include "core/snapshot_codec.h"
#include "core/voxel_map.h"
#include "planner_service/hierarchical_planner.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"

ABSL_FLAG(std::string, scene, "palace", "built-in scene to fly around");
ABSL_FLAG(int, requests, 20, "timed planning requests");
ABSL_FLAG(int, warmup_frames, 24, "depth frames before the first request");
ABSL_FLAG(int, frames_per_request, 4, "depth frames between requests");
ABSL_FLAG(double, spacing_m, 0.3, "distance flown between depth frames");
ABSL_FLAG(int, predict_every, 1, "a new M_P sample every so many requests");
ABSL_FLAG(int, predicted_points, 16384, "points of M_P (2 N_C in the paper)");
ABSL_FLAG(bool, enable_ghpr, true, "the internal space S_I (PlannerParams.enable_ghpr)");
ABSL_FLAG(int, threads, 2, "planner threads (HierarchicalPlannerOptions.threads)");
ABSL_FLAG(std::string, markdown, "", "also write the report to this file");

namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double at = q * (v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(at);
  return i + 1 < v.size() ? v[i] + (at - i) * (v[i + 1] - v[i]) : v.back();
}

// A pose every `spacing` metres on a rectangle `offset` outside the bounds,
// facing the building (as predrecon-bench-map flies).
predrecon::Pose4 OrbitPose(const predrecon::Bounds3d& b, double offset, double height, double along) {
  const Eigen::Vector2d lo = b.min().head<2>() - Eigen::Vector2d::Constant(offset);
  const Eigen::Vector2d hi = b.max().head<2>() + Eigen::Vector2d::Constant(offset);
  const double w = hi.x() - lo.x(), h = hi.y() - lo.y();
  double s = std::fmod(along, 2 * (w + h));
  predrecon::Pose4 p;
  if (s < w) {
    p.position_m = {lo.x() + s, lo.y(), height};
    p.yaw_rad = M_PI / 2;
  } else if ((s -= w) < h) {
    p.position_m = {hi.x(), lo.y() + s, height};
    p.yaw_rad = M_PI;
  } else if ((s -= h) < w) {
    p.position_m = {hi.x() - s, hi.y(), height};
    p.yaw_rad = -M_PI / 2;
  } else {
    s -= w;
    p.position_m = {lo.x(), hi.y() - s, height};
    p.yaw_rad = 0;
  }
  return p;
}

predrecon::v1::Bounds ToProtoBounds(const predrecon::Bounds3d& b) {
  predrecon::v1::Bounds out;
  out.mutable_min_m()->set_x(b.min().x()), out.mutable_min_m()->set_y(b.min().y()), out.mutable_min_m()->set_z(b.min().z());
  out.mutable_max_m()->set_x(b.max().x()), out.mutable_max_m()->set_y(b.max().y()), out.mutable_max_m()->set_z(b.max().z());
  return out;
}

// The stages of one request, milliseconds.
struct Sample {
  double snapshot_decode = 0, map_esdf = 0, uncovered = 0, ghpr = 0, clustering = 0, viewpoints = 0, cost_matrix = 0,
         atsp = 0, local = 0, trajectory = 0, plan = 0, total = 0, cpu = 0;
  int viewpoint_count = 0;
};

struct Column {
  const char* name;
  double Sample::*field;
};
constexpr Column kColumns[] = {{"snapshot decode", &Sample::snapshot_decode},
                               {"map + ESDF", &Sample::map_esdf},
                               {"uncovered", &Sample::uncovered},
                               {"internal space (GHPR)", &Sample::ghpr},
                               {"clustering", &Sample::clustering},
                               {"viewpoints", &Sample::viewpoints},
                               {"cost matrix", &Sample::cost_matrix},
                               {"ATSP", &Sample::atsp},
                               {"local", &Sample::local},
                               {"trajectory", &Sample::trajectory},
                               {"Plan() wall", &Sample::plan},
                               {"total (decode + Plan)", &Sample::total},
                               {"Plan() CPU, all threads", &Sample::cpu}};

// CPU time of the process (all threads), milliseconds: the work, less
// dependent on the machine's load than the wall-clock times.
double CpuMs() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// The 1-minute load average (0 where it cannot be read).
double LoadAverage() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Per-stage latency of the hierarchical planner on simulated planning requests.\n"
                              "Usage: predrecon-bench-planner [--scene=palace] [--requests=20] [--markdown=FILE]",
                              "tools/bench_planner_main.cc");
  using namespace predrecon;
  auto scene = sim::BuiltInScene(absl::GetFlag(FLAGS_scene));
  if (!scene.ok()) {
    std::cerr << "predrecon-bench-planner: " << scene.status().message() << "\n";
    return 2;
  }
  auto renderer = sim::Renderer::Create(*scene);
  if (!renderer.ok()) {
    std::cerr << "predrecon-bench-planner: " << renderer.status().message() << "\n";
    return 1;
  }
  const PinholeCamera depth_camera = PinholeCamera::FromFov(640, 480, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  VoxelMapOptions map_options;  // the paper's 45 x 45 x 23 m map at 0.1 m
  auto map = VoxelMap::Create(map_options);
  if (!map.ok()) return 1;
  DepthIntegrator integrator;

  v1::MissionConfig config = DefaultMissionConfig();
  *config.mutable_target_bounds() = ToProtoBounds(scene->target_bounds);
  const std::string drone = "bench-1";
  const int requests = std::max(1, absl::GetFlag(FLAGS_requests));
  const int per_request = std::max(1, absl::GetFlag(FLAGS_frames_per_request));
  const double spacing = absl::GetFlag(FLAGS_spacing_m);
  const int predict_every = std::max(1, absl::GetFlag(FLAGS_predict_every));

  planner::HierarchicalPlannerOptions stateless_options;
  stateless_options.cache_drones = 0;
  stateless_options.threads = absl::GetFlag(FLAGS_threads);
  planner::HierarchicalPlannerOptions cached_options;
  cached_options.threads = absl::GetFlag(FLAGS_threads);
  std::unique_ptr<planner::Planner> stateless = planner::MakeHierarchicalPlanner(stateless_options);
  std::unique_ptr<planner::Planner> cached = planner::MakeHierarchicalPlanner(cached_options);
  std::vector<Sample> samples[2];
  std::vector<std::string> statuses[2];
  std::string messages[2];

  const double load_before = LoadAverage();
  PointCloud3f prediction;
  int frame = 0;
  const int total_frames = absl::GetFlag(FLAGS_warmup_frames) + requests * per_request;
  Pose4 pose;
  for (int r = -1; r < requests; ++r) {
    const int until = r < 0 ? absl::GetFlag(FLAGS_warmup_frames) : frame + per_request;
    for (; frame < until; ++frame) {
      pose = OrbitPose(scene->target_bounds, 7.0, 4.0, frame * spacing);
      auto depth = renderer->RenderDepth(depth_camera, CameraPoseInWorld(pose));
      if (!depth.ok() || !integrator.Integrate(*depth, &*map).ok()) return 1;
      std::fprintf(stderr, "\rframe %d/%d", frame + 1, total_frames);
    }
    if (r < 0) continue;
    if (r % predict_every == 0) {
      sim::SurfaceSamplingOptions s;
      s.count = absl::GetFlag(FLAGS_predicted_points);
      s.seed = static_cast<uint64_t>(r);
      auto truth = sim::SampleExteriorSurface(*renderer, scene->target, s);
      if (!truth.ok()) return 1;
      prediction = *std::move(truth);
    }
    auto snapshot = EncodeSnapshot(map->ToSnapshotContent());
    if (!snapshot.ok()) return 1;
    for (int which = 0; which < 2; ++which) {
      planner::PlanInput input;
      input.drone_id = drone;
      input.request_id = absl::StrFormat("r%d", r);
      const auto t0 = Clock::now();
      auto content = DecodeSnapshot(*snapshot, "map");
      if (!content.ok()) return 1;
      input.map = *std::move(content);
      input.map_crc32 = snapshot->payload_crc32();
      input.decode_ms = Ms(t0, Clock::now());
      input.predicted_surface = prediction;
      input.pose = pose;
      input.config = config;
      input.mode = v1::PLAN_MODE_COVERAGE;
      input.params.set_enable_ghpr(absl::GetFlag(FLAGS_enable_ghpr));
      const auto t1 = Clock::now();
      const double cpu0 = CpuMs();
      auto plan = (which == 0 ? stateless : cached)->Plan(input, StopCondition::WithTimeout(absl::Seconds(30)));
      const auto t2 = Clock::now();
      const double cpu1 = CpuMs();
      if (!plan.ok()) {
        std::cerr << "\npredrecon-bench-planner: request " << r << ": " << plan.status() << "\n";
        return 1;
      }
      const v1::PlannerTimings& t = plan->timings();
      Sample s;
      s.snapshot_decode = input.decode_ms;
      s.map_esdf = t.map_sync_ms();
      s.uncovered = t.uncovered_ms();
      s.ghpr = t.ghpr_ms();
      s.clustering = t.clustering_ms();
      s.viewpoints = t.viewpoints_ms();
      s.cost_matrix = t.cost_matrix_ms();
      s.atsp = t.atsp_ms();
      s.local = t.local_ms();
      s.trajectory = t.trajectory_ms();
      s.plan = Ms(t1, t2);
      s.total = Ms(t0, t2);
      s.cpu = cpu1 - cpu0;
      s.viewpoint_count = plan->global_viewpoints_size();
      messages[which] = plan->message();
      samples[which].push_back(s);
      statuses[which].push_back(v1::PlanStatus_Name(plan->status()));
    }
    std::fprintf(stderr, "\rrequest %d/%d: from scratch %.1f ms, cached %.1f ms      \n", r + 1, requests,
                 samples[0].back().total, samples[1].back().total);
  }
  std::fprintf(stderr, "\n");

  int same_status = 0;
  for (int r = 0; r < requests; ++r) same_status += statuses[0][r] == statuses[1][r];
  std::ostringstream out;
  out << absl::StrFormat(
      "Planner latency on `%s` (%d requests of one drone, %d depth frames apart, %.2f m of flight each; M_P %d points, "
      "a new sample every %d request(s); internal space %s; %d planner thread(s), %u hardware threads; load average "
      "%.1f before, %.1f after)\n\n",
      absl::GetFlag(FLAGS_scene), requests, per_request, per_request * spacing, absl::GetFlag(FLAGS_predicted_points),
      predict_every, absl::GetFlag(FLAGS_enable_ghpr) ? "on" : "off", absl::GetFlag(FLAGS_threads),
      std::thread::hardware_concurrency(), load_before, LoadAverage());
  out << "| stage | from scratch p50 (ms) | p95 | with per-drone cache p50 (ms) | p95 |\n|---|---|---|---|---|\n";
  for (const Column& c : kColumns) {
    std::vector<double> a, b;
    for (const Sample& s : samples[0]) a.push_back(s.*c.field);
    for (const Sample& s : samples[1]) b.push_back(s.*c.field);
    out << absl::StrFormat("| %s | %.1f | %.1f | %.1f | %.1f |\n", c.name, Quantile(a, 0.5), Quantile(a, 0.95),
                           Quantile(b, 0.5), Quantile(b, 0.95));
  }
  std::vector<double> viewpoints;
  for (const Sample& s : samples[1]) viewpoints.push_back(s.viewpoint_count);
  out << absl::StrFormat(
      "\nSame plan status from both planners in %d of %d requests (last: %s / %s); %.0f global viewpoints (median).\n"
      "Last plan: %s\n",
      same_status, requests, statuses[0].back(), statuses[1].back(), Quantile(viewpoints, 0.5), messages[1]);
  std::cout << out.str();
  const std::string markdown = absl::GetFlag(FLAGS_markdown);
  if (!markdown.empty()) {
    std::ofstream file(markdown);
    file << out.str();
    if (!file) {
      std::cerr << "predrecon-bench-planner: cannot write " << markdown << "\n";
      return 1;
    }
  }
  return 0;
}
