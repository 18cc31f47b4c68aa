#include "client/offline_plan.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <google/protobuf/text_format.h>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/dataset.h"
#include "client/mission.h"
#include "core/esdf.h"
#include "core/point_cloud_io.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"
#include "core/voxel_map.h"

namespace predrecon::client {
namespace {

struct FullKnowledge {
  std::unique_ptr<VoxelMap> map;
  std::unique_ptr<Esdf> esdf;
};

// The occupancy map of a point set: every voxel a point falls in is occupied;
// everything else stays unknown, which the offline planner treats as free.
absl::StatusOr<FullKnowledge> MapOfPoints(const std::vector<Eigen::Vector3f>& points, const v1::MissionConfig& config,
                                          const OfflineFlightOptions& options) {
  VoxelMapOptions map_options;
  map_options.resolution_m = options.map_resolution_m;
  map_options.bounds_m = MissionMapBounds(config, options.map_margin_m);
  auto map = VoxelMap::Create(map_options);
  if (!map.ok()) return map.status();
  FullKnowledge k;
  k.map = std::make_unique<VoxelMap>(std::move(*map));
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3i v = k.map->VoxelIndex(p.cast<double>());
    if (!k.map->InMap(v)) continue;
    VoxelState before, after;
    for (int hit = 0; hit < 4 && !k.map->IsOccupied(v); ++hit) k.map->Update(v, true, &before, &after);
  }
  k.map->BumpVersion();
  auto esdf = Esdf::Create(k.map.get());
  if (!esdf.ok()) return esdf.status();
  k.esdf = std::move(*esdf);
  k.esdf->Rebuild();
  return k;
}

planner::OfflinePlanProblem Problem(const v1::MissionConfig& config, const FullKnowledge& k,
                                    const OfflineFlightOptions& options) {
  planner::OfflinePlanProblem problem = planner::ProblemFromConfig(config);
  problem.map = k.map.get();
  problem.esdf = k.esdf.get();
  problem.start = MissionStartPose(config, options.start_azimuth_rad, options.start_standoff_m);
  return problem;
}

v1::CoveragePlan Finish(const planner::OfflinePlan& plan, const planner::OfflinePlanProblem& problem,
                        const v1::MissionConfig& config, const std::string& source) {
  v1::CoveragePlan out;
  planner::ToProto(plan, problem, &out);
  out.set_source(source);
  *out.mutable_config() = config;
  out.set_writer("predrecon-plan-offline 0.1.0");
  return out;
}

StopCondition Budget(const OfflineFlightOptions& options) {
  return options.time_budget_s > 0 ? StopCondition::WithTimeout(absl::Seconds(options.time_budget_s)) : StopCondition();
}

double Share(const std::vector<uint8_t>& flags) {
  if (flags.empty()) return 0.0;
  return static_cast<double>(std::count(flags.begin(), flags.end(), 1)) / flags.size();
}

}  // namespace

absl::StatusOr<v1::CoveragePlan> PlanOfflineForSurface(const std::vector<Eigen::Vector3f>& occupied_m,
                                                       PointCloud3f surface, const std::string& name,
                                                       const v1::MissionConfig& config,
                                                       const OfflineFlightOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  const StopCondition stop = Budget(options);
  auto known = MapOfPoints(occupied_m, config, options);
  if (!known.ok()) return known.status();
  planner::OfflinePlanProblem problem = Problem(config, *known, options);
  problem.surface = std::move(surface);
  auto plan = planner::PlanOfflineCoverage(problem, options.planner, stop);
  if (!plan.ok()) return plan.status();
  v1::CoveragePlan out = Finish(*plan, problem, config, name);
  out.mutable_stats()->set_expected_covered_share(Share(plan->flown_covered));
  return out;
}

absl::Status OfflineFlightOptions::Validate() const {
  if (!(map_resolution_m >= 0.05 && map_resolution_m <= 1.0)) {
    return absl::InvalidArgumentError("map_resolution_m: must be in [0.05, 1]");
  }
  if (!(surface_density_per_m2 > 0 && surface_density_per_m2 <= 100)) {
    return absl::InvalidArgumentError("surface_density_per_m2: must be in (0, 100]");
  }
  if (!(time_budget_s >= 0)) return absl::InvalidArgumentError("time_budget_s: must be >= 0");
  return absl::OkStatus();
}

absl::StatusOr<v1::CoveragePlan> PlanReflight(const std::string& mission_dir, const v1::MissionConfig& config,
                                              const OfflineFlightOptions& options) {
  const StopCondition stop = Budget(options);
  auto cloud = ReadPointCloud(mission_dir + "/map.ply");
  if (!cloud.ok()) return cloud.status();
  if (!cloud->has_normals()) {
    return absl::InvalidArgumentError(absl::StrCat(mission_dir, "/map.ply: has no normals (predrecon-fly writes them)"));
  }
  auto manifest = ReadManifest(mission_dir + "/manifest.csv");
  if (!manifest.ok()) return manifest.status();
  auto known = MapOfPoints(cloud->points_m, config, options);
  if (!known.ok()) return known.status();
  planner::OfflinePlanProblem problem = Problem(config, *known, options);
  // The map's surface voxels (0.1 m in a mission) thinned to the planning density.
  problem.surface = planner::ThinSurface(*cloud, 1.0 / std::sqrt(options.surface_density_per_m2));
  for (Eigen::Vector3f& n : problem.surface.normals) n.normalize();
  std::vector<Pose4> views;
  for (const ManifestRow& row : *manifest) views.push_back(row.pose);
  const std::vector<uint8_t> before = planner::CoveredByViews(problem, options.planner, views);
  problem.target.resize(before.size());
  for (size_t i = 0; i < before.size(); ++i) problem.target[i] = !before[i];
  auto plan = planner::PlanOfflineCoverage(problem, options.planner, stop);
  if (!plan.ok()) return plan.status();
  v1::CoveragePlan out = Finish(*plan, problem, config, absl::StrCat("re-flight of ", mission_dir));
  out.mutable_stats()->set_prior_covered_share(Share(before));
  out.mutable_stats()->set_expected_covered_share(Share(plan->flown_covered));
  return out;
}

absl::Status WriteCoveragePlan(const v1::CoveragePlan& plan, const std::string& path) {
  const bool text = absl::EndsWith(path, ".textproto") || absl::EndsWith(path, ".txtpb");
  std::string bytes;
  if (text) {
    if (!google::protobuf::TextFormat::PrintToString(plan, &bytes)) {
      return absl::InternalError(absl::StrCat(path, ": cannot print the plan"));
    }
  } else if (!plan.SerializeToString(&bytes)) {
    return absl::InternalError(absl::StrCat(path, ": cannot serialise the plan"));
  }
  // A temporary file renamed into place: a crash leaves the old plan or the new one.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!f) return absl::UnavailableError(absl::StrCat("cannot write ", tmp));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot rename ", tmp, " to ", path, ": ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<v1::CoveragePlan> ReadCoveragePlan(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return absl::NotFoundError(absl::StrCat("cannot open plan ", path));
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string bytes = ss.str();
  v1::CoveragePlan plan;
  const bool text = absl::EndsWith(path, ".textproto") || absl::EndsWith(path, ".txtpb");
  if (text ? !google::protobuf::TextFormat::ParseFromString(bytes, &plan) : !plan.ParseFromString(bytes)) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a predrecon.v1.CoveragePlan"));
  }
  if (plan.format_version() != 1) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": format_version ", plan.format_version(), ", want 1"));
  }
  const v1::Trajectory& t = plan.trajectory();
  if (t.sample_yaws_rad_size() < 2 || t.sample_positions_m_size() != 3 * t.sample_yaws_rad_size() ||
      !(t.sample_period_s() > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": trajectory: needs >= 2 samples with positions and a period"));
  }
  return plan;
}

}  // namespace predrecon::client
