// predrecon-bench-map: measures the world-and-map components on a built-in
// scene and prints a Markdown report (docs/benchmarks.md):
//  - depth-frame integration, ours against OctoMap's insertPointCloud on the
//    same rays in the same run, and how far the two maps agree;
//  - the incremental ESDF update per frame;
//  - snapshot size and encode/decode time of the final map;
//  - depth and colour render times.
// The frames come from an orbit around the scene (7 m outside its bounds,
// 4 m up, facing the building). Both integrators run on one thread.
//
//   predrecon-bench-map [--scene=palace] [--frames=32] [--markdown=FILE]
#include <octomap/octomap.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/str_format.h"
#include "core/cli.h"
#include "core/depth_integrator.h"
#include "core/esdf.h"
#include "core/snapshot_codec.h"
#include "core/voxel_map.h"
#include "sim/building_generator.h"
#include "sim/renderer.h"

ABSL_FLAG(std::string, scene, "palace", "built-in scene to fly around");
ABSL_FLAG(int, frames, 32, "timed depth frames, flown along the orbit");
ABSL_FLAG(double, spacing_m, 0.25, "distance between timed frames (0.85 m/s at 3.4 Hz)");
ABSL_FLAG(double, survey_spacing_m, 1.0, "then the rest of the orbit, untimed, a frame every so many metres");
ABSL_FLAG(int, threads, 0, "threads of our integrator in the multi-threaded run (0: one per core)");
ABSL_FLAG(std::string, markdown, "", "also write the report to this file");

namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// Poses every `spacing` metres on a rectangle `offset` outside the bounds,
// facing the building, from `start` metres along it to `stop`.
std::vector<predrecon::Pose4> Orbit(const predrecon::Bounds3d& b, double offset, double height, double spacing,
                                    double start, double stop) {
  const Eigen::Vector2d lo = b.min().head<2>() - Eigen::Vector2d::Constant(offset);
  const Eigen::Vector2d hi = b.max().head<2>() + Eigen::Vector2d::Constant(offset);
  const double w = hi.x() - lo.x(), h = hi.y() - lo.y(), perimeter = 2 * (w + h);
  std::vector<predrecon::Pose4> poses;
  for (double along = start; along < std::min(stop, perimeter); along += spacing) {
    double s = along;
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
    poses.push_back(p);
  }
  return poses;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Benchmarks map integration (against OctoMap), the ESDF, snapshots and rendering.\n"
                              "Usage: predrecon-bench-map [--scene=palace] [--frames=32] [--markdown=FILE]",
                              "tools/bench_map_main.cc");
  using namespace predrecon;
  auto scene = sim::BuiltInScene(absl::GetFlag(FLAGS_scene));
  if (!scene.ok()) {
    std::cerr << "predrecon-bench-map: " << scene.status().message() << "\n";
    return 2;
  }
  auto renderer = sim::Renderer::Create(*scene);
  if (!renderer.ok()) {
    std::cerr << "predrecon-bench-map: " << renderer.status().message() << "\n";
    return 1;
  }
  const PinholeCamera depth_camera = PinholeCamera::FromFov(640, 480, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  const PinholeCamera color_camera = PinholeCamera::FromFov(1280, 720, 80 * M_PI / 180, 60 * M_PI / 180, 0.25, 50.0);
  const int n = std::max(1, absl::GetFlag(FLAGS_frames));
  const double spacing = absl::GetFlag(FLAGS_spacing_m);
  // Start at a corner so the timed stretch sees two faces of the building.
  const auto poses = Orbit(scene->target_bounds, 7.0, 4.0, spacing, 0.0, spacing * n);
  const auto survey = Orbit(scene->target_bounds, 7.0, 4.0, absl::GetFlag(FLAGS_survey_spacing_m), spacing * n, 1e9);

  VoxelMapOptions map_options;  // the paper's 45 x 45 x 23 m map at 0.1 m
  auto map = VoxelMap::Create(map_options);
  auto map1 = VoxelMap::Create(map_options);      // the same frames, integrated on one thread
  auto map_walk = VoxelMap::Create(map_options);  // and by the plain ray walk
  if (!map.ok() || !map1.ok() || !map_walk.ok()) return 1;
  auto esdf = Esdf::Create(&*map).value();
  DepthIntegratorOptions multi;
  multi.num_threads = absl::GetFlag(FLAGS_threads);
  DepthIntegrator integrator(multi);
  DepthIntegratorOptions single;
  single.num_threads = 1;
  DepthIntegrator integrator1(single);
  DepthIntegratorOptions walk_options;
  walk_options.method = DepthIntegratorOptions::Method::kRayWalk;
  walk_options.num_threads = 1;
  DepthIntegrator walker(walk_options);
  const int threads = multi.num_threads > 0 ? multi.num_threads
                                            : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
  octomap::OcTree tree(map_options.resolution_m);
  tree.setProbHit(map_options.p_hit);
  tree.setProbMiss(map_options.p_miss);
  tree.setClampingThresMin(map_options.p_clamp_min);
  tree.setClampingThresMax(map_options.p_clamp_max);
  tree.setOccupancyThres(map_options.p_occupied);
  const double max_range = DepthIntegratorOptions().max_ray_length_m;

  std::vector<double> depth_ms, ours_ms, ours1_ms, walk_ms, octo_ms, esdf_ms, hit_ms, free_ms;
  int64_t rays = 0, visits = 0, updated = 0;
  for (int f = 0; f < n; ++f) {
    const Eigen::Isometry3d T_W_C = CameraPoseInWorld(poses[f]);
    auto t0 = Clock::now();
    auto frame = renderer->RenderDepth(depth_camera, T_W_C);
    auto t1 = Clock::now();
    if (!frame.ok()) return 1;
    depth_ms.push_back(Ms(t0, t1));
    // The same rays for both: a return where there is one, a point beyond the
    // ray length where there is none (both then carve free space to it).
    std::vector<Eigen::Vector3f> points;
    octomap::Pointcloud cloud;
    points.reserve(depth_camera.pixel_count());
    for (int row = 0; row < depth_camera.height_px; ++row) {
      for (int col = 0; col < depth_camera.width_px; ++col) {
        const double d = frame->at(col, row);
        const Eigen::Vector3d ray = T_W_C.linear() * depth_camera.Ray(col + 0.5, row + 0.5);
        const Eigen::Vector3d p =
            T_W_C.translation() + (d > 0 ? Eigen::Vector3d(ray * d) : Eigen::Vector3d(ray.normalized() * 2 * max_range));
        points.push_back(p.cast<float>());
        cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      }
    }
    const Eigen::Vector3d o = T_W_C.translation();
    IntegrationResult result;
    IntegrationResult walk_result;
    t0 = Clock::now();
    if (!walker.IntegratePoints(points, o, &*map_walk, &walk_result).ok()) return 1;
    walk_ms.push_back(Ms(t0, Clock::now()));
    t0 = Clock::now();
    if (!integrator1.Integrate(*frame, &*map1).ok()) return 1;
    ours1_ms.push_back(Ms(t0, Clock::now()));
    t0 = Clock::now();
    if (!integrator.Integrate(*frame, &*map, &result).ok()) return 1;
    t1 = Clock::now();
    esdf->Update(result.newly_occupied, result.newly_freed);
    auto t2 = Clock::now();
    tree.insertPointCloud(cloud, octomap::point3d(o.x(), o.y(), o.z()), max_range);
    auto t3 = Clock::now();
    ours_ms.push_back(Ms(t0, t1));
    esdf_ms.push_back(Ms(t1, t2));
    octo_ms.push_back(Ms(t2, t3));
    rays += result.rays;
    visits += walk_result.voxel_visits;
    updated += result.voxels_updated;
    hit_ms.push_back(result.hit_seconds * 1e3);
    free_ms.push_back(result.free_seconds * 1e3);
    std::fprintf(stderr, "\rframe %d/%d: ours %.1f ms (hits %.1f, free %.1f), OctoMap %.1f ms, ESDF %.1f ms", f + 1, n,
                 ours_ms.back(), hit_ms.back(), free_ms.back(), octo_ms.back(), esdf_ms.back());
  }
  std::fprintf(stderr, "\n");
  const bool same_maps = EncodeSnapshot(map->ToSnapshotContent())->payload() ==
                         EncodeSnapshot(map1->ToSnapshotContent())->payload();

  // The rest of the orbit (ours only, untimed) so the map is a half-explored one.
  std::vector<double> survey_esdf_ms;
  for (std::size_t f = 0; f < survey.size(); ++f) {
    const Eigen::Isometry3d T_W_C = CameraPoseInWorld(survey[f]);
    auto frame = renderer->RenderDepth(depth_camera, T_W_C);
    if (!frame.ok()) return 1;
    IntegrationResult result;
    if (!integrator.Integrate(*frame, &*map, &result).ok()) return 1;
    auto a = Clock::now();
    esdf->Update(result.newly_occupied, result.newly_freed);
    survey_esdf_ms.push_back(Ms(a, Clock::now()));
    std::fprintf(stderr, "\rsurvey %zu/%zu", f + 1, survey.size());
  }
  std::fprintf(stderr, "\n");

  // Agreement of the two maps over every voxel either of them knows.
  tree.expand();
  int64_t both_known = 0, same = 0, octo_only = 0, ours_only = 0, occ_same = 0, occ_union = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const octomap::point3d c = it.getCoordinate();
    const Eigen::Vector3d p(c.x(), c.y(), c.z());
    if (!map1->InMap(p)) continue;
    const VoxelState ours = map1->State(p);
    const bool octo_occ = tree.isNodeOccupied(*it);
    if (ours == VoxelState::kUnknown) {
      ++octo_only;
      if (octo_occ) ++occ_union;
      continue;
    }
    ++both_known;
    const bool ours_occ = ours == VoxelState::kOccupied;
    if (ours_occ == octo_occ) ++same;
    if (ours_occ || octo_occ) ++occ_union;
    if (ours_occ && octo_occ) ++occ_same;
  }
  int64_t ours_known = 0;
  {
    const SnapshotContent content = map1->ToSnapshotContent();
    for (const auto& b : content.blocks)
      for (uint8_t s : b.states) ours_known += s != 0;
  }
  ours_only = ours_known - both_known;

  // Snapshot of the final map.
  std::vector<double> encode_ms, decode_ms;
  std::size_t snapshot_bytes = 0;
  for (int i = 0; i < 5; ++i) {
    auto t0 = Clock::now();
    auto snapshot = EncodeSnapshot(map->ToSnapshotContent());
    auto t1 = Clock::now();
    auto back = DecodeSnapshot(*snapshot);
    auto t2 = Clock::now();
    if (!back.ok()) return 1;
    snapshot_bytes = snapshot->ByteSizeLong();
    encode_ms.push_back(Ms(t0, t1));
    decode_ms.push_back(Ms(t1, t2));
  }
  auto t0 = Clock::now();
  esdf->Rebuild();
  const double esdf_rebuild_ms = Ms(t0, Clock::now());

  // Colour renders from the orbit's first pose.
  std::vector<double> color_ms;
  for (int i = 0; i < 10; ++i) {
    auto a = Clock::now();
    auto image = renderer->RenderColor(color_camera, CameraPoseInWorld(poses[i % poses.size()]));
    color_ms.push_back(Ms(a, Clock::now()));
    if (!image.ok()) return 1;
  }

  const double ours = Median(ours_ms), ours1 = Median(ours1_ms), octo = Median(octo_ms), walk = Median(walk_ms);
  // The sweep against the ray walk, over the voxels either knows.
  int64_t walk_known = 0, walk_differ = 0;
  {
    const SnapshotContent a = map1->ToSnapshotContent();
    for (const SnapshotBlock& block : a.blocks) {
      const Eigen::Vector3i base = block.index * a.geometry.block_size_vox;
      const int bs = a.geometry.block_size_vox;
      for (int i = 0; i < bs * bs * bs; ++i) {
        const Eigen::Vector3i v = base + Eigen::Vector3i(i % bs, (i / bs) % bs, i / (bs * bs));
        if (!map1->InMap(v)) continue;
        const VoxelState sa = map1->State(v), sb = map_walk->State(v);
        if (sa == VoxelState::kUnknown && sb == VoxelState::kUnknown) continue;
        ++walk_known;
        walk_differ += sa != sb;
      }
    }
  }
  std::ostringstream md;
  md << absl::StrFormat("Scene `%s`: %d timed depth frames (640 x 480, %ld rays each) %.2f m apart on an orbit 7 m "
                        "outside the building at 4 m height, then %zu untimed frames %.1f m apart for the rest of the "
                        "orbit; map 45 x 45 x 23 m at %.2f m; medians per frame.\n\n",
                        scene->name, n, static_cast<long>(rays / n), spacing, survey.size(),
                        absl::GetFlag(FLAGS_survey_spacing_m), map_options.resolution_m);
  md << "| measurement | median | note |\n|---|---|---|\n";
  md << absl::StrFormat("| depth frame integration, ours (frustum sweep), 1 thread | %.1f ms | %.2f M voxel updates a "
                        "frame |\n",
                        ours1, updated / 1e6 / n);
  md << absl::StrFormat("| depth frame integration, ours (frustum sweep), %d threads | %.1f ms | the same map as 1 "
                        "thread: %s |\n",
                        threads, ours, same_maps ? "yes" : "NO");
  md << absl::StrFormat("| depth frame integration, ours (ray walk, the reference), 1 thread | %.1f ms | %.1f M voxel "
                        "visits a frame; differs from the sweep in %ld of %ld voxels |\n",
                        walk, visits / 1e6 / n, static_cast<long>(walk_differ), static_cast<long>(walk_known));
  md << absl::StrFormat("| depth frame integration, OctoMap 1.9 insertPointCloud | %.1f ms | same rays, same run |\n",
                        octo);
  auto ratio = [&](const std::vector<double>& a) {
    std::vector<double> r;
    for (std::size_t i = 0; i < a.size(); ++i) r.push_back(octo_ms[i] / a[i]);
    return Median(r);
  };
  md << absl::StrFormat("| speed-up over OctoMap, 1 thread | %.1f x | median of per-frame ratios |\n", ratio(ours1_ms));
  md << absl::StrFormat("| speed-up over OctoMap, %d threads | %.1f x | median of per-frame ratios |\n", threads,
                        ratio(ours_ms));
  md << absl::StrFormat("| maps agree (state, voxels both know) | %.3f %% | %ld voxels; known only to ours %ld, only "
                        "to OctoMap %ld |\n",
                        100.0 * same / std::max<int64_t>(1, both_known), static_cast<long>(both_known),
                        static_cast<long>(ours_only), static_cast<long>(octo_only));
  md << absl::StrFormat("| occupied voxels agree (IoU) | %.3f %% | |\n",
                        100.0 * occ_same / std::max<int64_t>(1, occ_union));
  md << absl::StrFormat("| incremental ESDF update per frame | %.1f ms | max distance %.1f m; %.1f ms on the survey "
                        "frames |\n",
                        Median(esdf_ms), esdf->max_distance_m(), Median(survey_esdf_ms));
  md << absl::StrFormat("| ESDF rebuild, whole final map | %.1f ms | %ld occupied voxels |\n", esdf_rebuild_ms,
                        static_cast<long>(map->occupied_count()));
  md << absl::StrFormat("| snapshot of the final map | %.1f KiB | %ld blocks, %ld occupied voxels |\n",
                        snapshot_bytes / 1024.0, static_cast<long>(map->allocated_blocks()),
                        static_cast<long>(map->occupied_count()));
  md << absl::StrFormat("| snapshot encode + decode | %.1f + %.1f ms | median of 5 |\n", Median(encode_ms),
                        Median(decode_ms));
  md << absl::StrFormat("| depth render 640 x 480 | %.1f ms | Embree, %d frames |\n", Median(depth_ms), n);
  md << absl::StrFormat("| colour render 1280 x 720 | %.1f ms | Embree, 10 images |\n", Median(color_ms));
  std::cout << md.str();
  const std::string path = absl::GetFlag(FLAGS_markdown);
  if (!path.empty()) std::ofstream(path) << md.str();
  return 0;
}
