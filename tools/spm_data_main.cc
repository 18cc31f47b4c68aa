// predrecon-spm-data: makes SPM training pairs from procedural buildings
// (issue 4). For building i: sim::RandomBuildingSpec(seed + i), its complete
// exterior surface (sim::SampleExteriorSurface, the target) and several
// partial views, each the surface voxels of a VoxelMap integrated along a
// random partial flight (up to three segments, each one side, an arc, a
// low orbit, a mission's first look or a pass over the roof, of up to
// --frames depth frames, stopping at a completeness drawn
// from [--min_completeness, --max_completeness]), down-sampled to
// --input_points. A view records its first segment's kind. Deterministic from
// --seed; train/val/test split by building; shards of --buildings_per_shard
// buildings plus manifest.json; resumable (finished shards are kept).
//
//   predrecon-spm-data --out=data/spm --buildings=2000 [--views=5] [--seed=1]
//   predrecon-spm-data --out=data/spm_palace --scene=palace --buildings=1 --views=4
//
// Exit status: 0 on success, 1 on an error, 2 on bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/camera.h"
#include "core/cli.h"
#include "core/depth_integrator.h"
#include "core/point_cloud_io.h"
#include "core/status_macros.h"
#include "core/voxel_map.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "spm_service/dataset.h"

ABSL_FLAG(std::string, out, "", "output folder (created); shard_NNNNN.bin files and manifest.json");
ABSL_FLAG(int, buildings, 100, "number of buildings (seeds seed .. seed + buildings - 1)");
ABSL_FLAG(int, views, 5, "partial views per building");
ABSL_FLAG(uint64_t, seed, 1, "base seed: building i uses sim::RandomBuildingSpec(seed + i)");
ABSL_FLAG(int, buildings_per_shard, 16, "buildings per shard file");
ABSL_FLAG(int, input_points, 8192, "N_C: partial clouds are down-sampled to at most this many points");
ABSL_FLAG(int, target_points, 16384, "points of the complete target cloud");
ABSL_FLAG(int, frames, 60,
          "most depth frames per partial flight (the map needs about 3 hits per voxel: p_hit 0.65, occupied 0.8, "
          "so a sparse flight leaves most of what it saw unknown)");
ABSL_FLAG(bool, ray_walk, true, "integrate with the per-ray walk (faster than the frustum sweep at low resolution)");
ABSL_FLAG(double, min_completeness, 0.10, "lowest completeness of a partial view (fraction of target points)");
ABSL_FLAG(double, max_completeness, 0.80, "highest completeness of a partial view");
ABSL_FLAG(int, width_px, 160, "depth camera width (the field of view is the default camera's 60 x 47 degrees)");
ABSL_FLAG(int, height_px, 120, "depth camera height");
ABSL_FLAG(double, resolution_m, 0.1, "voxel size of the maps");
ABSL_FLAG(double, val_fraction, 0.1, "fraction of buildings in the validation split");
ABSL_FLAG(double, test_fraction, 0.1, "fraction of buildings in the test split");
ABSL_FLAG(bool, verbose, false, "print each flight attempt and the time spent per building stage");
ABSL_FLAG(int, threads, 2, "render and integration threads");
ABSL_FLAG(std::string, flights, "missions",
          "partial flights: missions (one side, arc, low orbit, a mission's first look, a pass over the roof; "
          "every pose outside the building) or shipped (the first three as the shipped weights' data had them)");
ABSL_FLAG(std::string, scene, "",
          "a built-in scene (palace, village_house, box_house) instead of random buildings: every building index "
          "is that scene with other flights (for evaluation pictures; all records go to the test split)");

namespace {

using predrecon::PointCloud3f;
using predrecon::Pose4;
using predrecon::spm::BuildingRecord;
using predrecon::spm::FlightKind;
using predrecon::spm::PartialView;

predrecon::spm::FlightSet FlightSetFlag() {
  return absl::GetFlag(FLAGS_flights) == "shipped" ? predrecon::spm::FlightSet::kShipped
                                                   : predrecon::spm::FlightSet::kMissions;
}

// Fraction of `target` within one voxel (3 x 3 x 3 neighbourhood) of an occupied voxel.
double Completeness(const predrecon::VoxelMap& map, const std::vector<Eigen::Vector3f>& target) {
  int64_t hit = 0;
  for (const Eigen::Vector3f& p : target) {
    const Eigen::Vector3i v = map.VoxelIndex(p.cast<double>());
    bool found = false;
    for (int dz = -1; dz <= 1 && !found; ++dz)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dx = -1; dx <= 1 && !found; ++dx) found = map.IsOccupied(v + Eigen::Vector3i(dx, dy, dz));
    hit += found;
  }
  return target.empty() ? 0.0 : static_cast<double>(hit) / target.size();
}

absl::StatusOr<BuildingRecord> MakeBuilding(uint64_t base_seed, uint32_t index) {
  BuildingRecord record;
  record.building_index = index;
  record.seed = base_seed + index;
  const auto t_start = std::chrono::steady_clock::now();
  const std::string scene_name = absl::GetFlag(FLAGS_scene);
  record.split = scene_name.empty() ? predrecon::spm::SplitOfBuilding(base_seed, index, absl::GetFlag(FLAGS_val_fraction),
                                                                      absl::GetFlag(FLAGS_test_fraction))
                                    : predrecon::spm::Split::kTest;
  ASSIGN_OR_RETURN(predrecon::sim::Scene scene, scene_name.empty() ? predrecon::sim::RandomScene(record.seed)
                                                                   : predrecon::sim::BuiltInScene(scene_name));
  predrecon::sim::RendererOptions render_options;
  render_options.num_threads = absl::GetFlag(FLAGS_threads);
  ASSIGN_OR_RETURN(predrecon::sim::Renderer renderer, predrecon::sim::Renderer::Create(scene, render_options));
  predrecon::sim::SurfaceSamplingOptions sampling;
  sampling.count = absl::GetFlag(FLAGS_target_points);
  sampling.seed = record.seed;
  ASSIGN_OR_RETURN(PointCloud3f target, predrecon::sim::SampleExteriorSurface(renderer, scene.target, sampling));
  record.target_m = std::move(target.points_m);
  const auto t_target = std::chrono::steady_clock::now();
  if (absl::GetFlag(FLAGS_verbose)) {
    std::fprintf(stderr, "building %u: scene + target %.2f s, size %.1f x %.1f x %.1f m\n", index,
                 std::chrono::duration<double>(t_target - t_start).count(), scene.target_bounds.sizes().x(),
                 scene.target_bounds.sizes().y(), scene.target_bounds.sizes().z());
  }

  const predrecon::PinholeCamera camera = predrecon::PinholeCamera::FromFov(
      absl::GetFlag(FLAGS_width_px), absl::GetFlag(FLAGS_height_px), 2.0 * std::atan(320.0 / 554.26),
      2.0 * std::atan(240.0 / 554.26), 0.25, 11.0);
  predrecon::VoxelMapOptions map_options;
  map_options.resolution_m = absl::GetFlag(FLAGS_resolution_m);
  const predrecon::Bounds3d& b = scene.target_bounds;
  // The target area only; the ground (z < 0.15 m) is left out of the map.
  map_options.bounds_m = predrecon::Bounds3d(Eigen::Vector3d(b.min().x() - 0.5, b.min().y() - 0.5, 0.15),
                                             b.max() + Eigen::Vector3d::Constant(0.5));
  predrecon::DepthIntegratorOptions integrator_options;
  integrator_options.num_threads = absl::GetFlag(FLAGS_threads);
  if (absl::GetFlag(FLAGS_ray_walk)) integrator_options.method = predrecon::DepthIntegratorOptions::Method::kRayWalk;
  const double lo = absl::GetFlag(FLAGS_min_completeness), hi = absl::GetFlag(FLAGS_max_completeness);
  for (int view = 0; view < absl::GetFlag(FLAGS_views); ++view) {
    std::mt19937_64 rng(record.seed * 7919 + view);
    const double wanted = predrecon::spm::Uniform(rng, lo, hi);
    for (int attempt = 0; attempt < 3; ++attempt) {
      ASSIGN_OR_RETURN(predrecon::VoxelMap map, predrecon::VoxelMap::Create(map_options));
      predrecon::DepthIntegrator integrator(integrator_options);
      double completeness = 0.0;
      uint32_t frames = 0;
      // Up to three flight segments on one map (a drone mid-mission), until the wanted completeness.
      FlightKind kind = FlightKind::kOneSide;
      for (int segment = 0; segment < 3 && completeness < wanted; ++segment) {
        const predrecon::spm::PartialFlight flight = predrecon::spm::RandomFlight(b, absl::GetFlag(FLAGS_frames), FlightSetFlag(), rng);
        if (segment == 0) kind = flight.kind;
        for (std::size_t k = 0; k < flight.poses.size() && completeness < wanted; ++k) {
          ASSIGN_OR_RETURN(predrecon::DepthFrame frame, renderer.RenderDepth(camera, predrecon::CameraPoseInWorld(
                                                                                         flight.poses[k], flight.pitch_rad[k])));
          RETURN_IF_ERROR(integrator.Integrate(frame, &map));
          ++frames;
          completeness = Completeness(map, record.target_m);
        }
      }
      if (absl::GetFlag(FLAGS_verbose)) {
        std::fprintf(stderr, "  view %d attempt %d: %s, %u frames, completeness %.3f (wanted %.3f), %zu voxels, %.2f s\n",
                     view, attempt, predrecon::spm::FlightKindName(kind).c_str(), frames, completeness, wanted,
                     static_cast<size_t>(map.occupied_count()),
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
      }
      if (completeness < lo || completeness > hi) continue;  // another flight
      PartialView v;
      v.flight = kind;
      v.frames = frames;
      v.completeness = static_cast<float>(completeness);
      v.points_m = predrecon::Downsample(map.SurfacePoints(), absl::GetFlag(FLAGS_input_points), rng()).points_m;
      if (v.points_m.size() < 64) continue;
      record.views.push_back(std::move(v));
      break;
    }
  }
  return record;
}

std::string FormatEta(double seconds) {
  const int s = static_cast<int>(seconds);
  return absl::StrFormat("%d:%02d:%02d", s / 3600, (s / 60) % 60, s % 60);
}

int Run() {
  const std::string out = absl::GetFlag(FLAGS_out);
  const int buildings = absl::GetFlag(FLAGS_buildings), per_shard = absl::GetFlag(FLAGS_buildings_per_shard);
  if (out.empty() || buildings <= 0 || per_shard <= 0 || absl::GetFlag(FLAGS_views) <= 0 ||
      absl::GetFlag(FLAGS_input_points) <= 0 || absl::GetFlag(FLAGS_min_completeness) < 0 ||
      absl::GetFlag(FLAGS_min_completeness) >= absl::GetFlag(FLAGS_max_completeness)) {
    std::fprintf(stderr, "predrecon-spm-data: need --out, positive counts and min < max completeness\n");
    return 2;
  }
  if (absl::GetFlag(FLAGS_flights) != "missions" && absl::GetFlag(FLAGS_flights) != "shipped") {
    std::fprintf(stderr, "predrecon-spm-data: --flights must be missions or shipped, not \"%s\"\n",
                 absl::GetFlag(FLAGS_flights).c_str());
    return 2;
  }
  std::filesystem::create_directories(out);
  const uint64_t seed = absl::GetFlag(FLAGS_seed);
  const int shards = (buildings + per_shard - 1) / per_shard;
  struct ShardInfo {
    std::string file;
    int first = 0, count = 0, pairs[3] = {0, 0, 0};
  };
  std::vector<ShardInfo> infos;
  const auto t0 = std::chrono::steady_clock::now();
  int64_t made_pairs = 0, made_buildings = 0;
  for (int s = 0; s < shards; ++s) {
    ShardInfo info;
    info.file = absl::StrFormat("shard_%05d.bin", s);
    info.first = s * per_shard;
    info.count = std::min(per_shard, buildings - info.first);
    const std::string path = out + "/" + info.file;
    std::vector<BuildingRecord> records;
    bool resumed = false;
    if (std::filesystem::exists(path)) {
      auto existing = predrecon::spm::ReadShard(path);
      if (existing.ok() && static_cast<int>(existing->size()) == info.count &&
          (existing->empty() || existing->front().seed == seed + info.first)) {
        records = std::move(*existing);
        resumed = true;
      }
    }
    if (!resumed) {
      for (int i = info.first; i < info.first + info.count; ++i) {
        auto record = MakeBuilding(seed, static_cast<uint32_t>(i));
        if (!record.ok()) {
          std::fprintf(stderr, "predrecon-spm-data: building %d (seed %llu) skipped: %s\n", i,
                       static_cast<unsigned long long>(seed + i), record.status().ToString().c_str());
          continue;
        }
        made_pairs += record->views.size();
        ++made_buildings;
        records.push_back(std::move(*record));
      }
      absl::Status written = predrecon::spm::WriteShard(path, records);
      if (!written.ok()) {
        std::fprintf(stderr, "predrecon-spm-data: %s\n", written.ToString().c_str());
        return 1;
      }
    }
    for (const BuildingRecord& r : records) info.pairs[static_cast<int>(r.split)] += r.views.size();
    infos.push_back(info);
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const int remaining_buildings = buildings - (info.first + info.count);
    const double per_building = made_buildings > 0 ? elapsed / made_buildings : 0.0;
    std::printf("[shard %d/%d]%s buildings %d/%d  pairs this run %lld  %.1f pairs/min  ETA %s\n", s + 1, shards,
                resumed ? " (kept)" : "", info.first + info.count, buildings, static_cast<long long>(made_pairs),
                elapsed > 0 ? 60.0 * made_pairs / elapsed : 0.0, FormatEta(per_building * remaining_buildings).c_str());
    std::fflush(stdout);
  }
  // Manifest (JSON): generation parameters and the shards with pairs per split.
  int totals[3] = {0, 0, 0};
  std::string shards_json;
  for (std::size_t i = 0; i < infos.size(); ++i) {
    const ShardInfo& in = infos[i];
    for (int k = 0; k < 3; ++k) totals[k] += in.pairs[k];
    absl::StrAppendFormat(&shards_json,
                          "    {\"file\": \"%s\", \"first_building\": %d, \"buildings\": %d, \"train_pairs\": %d, "
                          "\"val_pairs\": %d, \"test_pairs\": %d}%s\n",
                          in.file, in.first, in.count, in.pairs[0], in.pairs[1], in.pairs[2],
                          i + 1 < infos.size() ? "," : "");
  }
  std::ofstream manifest(out + "/manifest.json");
  manifest << absl::StrFormat(
      "{\n  \"format\": \"predrecon-spm-data\",\n  \"shard_version\": 1,\n  \"flights\": \"%s\",\n  \"seed\": %llu,\n  \"buildings\": %d,\n"
      "  \"views_per_building\": %d,\n  \"input_points\": %d,\n  \"target_points\": %d,\n  \"frames\": %d,\n"
      "  \"completeness\": [%.3f, %.3f],\n  \"camera_px\": [%d, %d],\n  \"resolution_m\": %.3f,\n"
      "  \"split_fractions\": {\"val\": %.3f, \"test\": %.3f},\n  \"pairs\": {\"train\": %d, \"val\": %d, \"test\": %d},\n"
      "  \"shards\": [\n%s  ]\n}\n",
      absl::GetFlag(FLAGS_flights), static_cast<unsigned long long>(seed), buildings, absl::GetFlag(FLAGS_views), absl::GetFlag(FLAGS_input_points),
      absl::GetFlag(FLAGS_target_points), absl::GetFlag(FLAGS_frames), absl::GetFlag(FLAGS_min_completeness),
      absl::GetFlag(FLAGS_max_completeness), absl::GetFlag(FLAGS_width_px), absl::GetFlag(FLAGS_height_px),
      absl::GetFlag(FLAGS_resolution_m), absl::GetFlag(FLAGS_val_fraction), absl::GetFlag(FLAGS_test_fraction),
      totals[0], totals[1], totals[2], shards_json);
  if (!manifest) {
    std::fprintf(stderr, "predrecon-spm-data: cannot write %s/manifest.json\n", out.c_str());
    return 1;
  }
  std::printf("done: %d train, %d val, %d test pairs in %s\n", totals[0], totals[1], totals[2], out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-spm-data: SPM training pairs from procedural buildings",
                              "tools/spm_data_main.cc");
  return Run();
}
