#include "client/sim_platform.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"
#include "core/validation.h"
#include "eval/pictures.h"
#include "sim/ground_truth.h"

namespace predrecon::client {

SimVehicle::Options SimVehicle::OptionsFor(const v1::MissionConfig& flown, const MissionOptions& options) {
  Options o;
  o.limits.v_max_mps = flown.limits().max_velocity_mps();
  o.limits.a_max_mps2 = flown.limits().max_acceleration_mps2();
  o.limits.yaw_rate_max_radps = flown.limits().max_yaw_rate_radps();
  o.depth_camera = PinholeCamera::FromProto(flown.depth_camera());
  o.depth_pitch_rad = flown.depth_camera().pitch_rad();
  o.depth_period_s = options.depth_period_s;
  o.capture_camera = CaptureCameraModel(flown);
  o.capture_pitch_rad = flown.capture_camera().pitch_rad();
  return o;
}

absl::StatusOr<std::unique_ptr<SimVehicle>> SimVehicle::Create(const sim::Renderer* world, const Options& options,
                                                               const Pose4& start) {
  std::unique_ptr<SimVehicle> vehicle(new SimVehicle(world, options));
  sim::UavState state;
  state.position_m = start.position_m;
  state.yaw_rad = start.yaw_rad;
  RETURN_IF_ERROR(vehicle->Place(state));
  vehicle->reference_ = HoldReference(vehicle->uav_->pose());
  return vehicle;
}

absl::Status SimVehicle::Place(const sim::UavState& state) {
  sim::UavLimits limits;
  limits.v_max_mps = o_.limits.v_max_mps;
  limits.a_max_mps2 = o_.limits.a_max_mps2;
  limits.yaw_rate_max_radps = o_.limits.yaw_rate_max_radps;
  auto uav = sim::Uav::Create(state, limits, world_);
  if (!uav.ok()) return uav.status();
  uav_ = std::make_unique<sim::Uav>(std::move(*uav));
  reported_contacts_ = 0;
  return absl::OkStatus();
}

VehicleState SimVehicle::state() const {
  const sim::UavState& s = uav_->state();
  VehicleState out;
  out.time_s = s.time_s;
  out.position_m = s.position_m;
  out.velocity_mps = s.velocity_mps;
  out.yaw_rad = s.yaw_rad;
  return out;
}

std::vector<Contact> SimVehicle::TakeContacts() {
  std::vector<Contact> out;
  for (; reported_contacts_ < uav_->collision_count(); ++reported_contacts_) {
    const sim::Collision& c = uav_->collisions()[reported_contacts_];
    out.push_back({c.time_s, c.position_m, c.is_ground});
  }
  return out;
}

absl::Status SimVehicle::Restore(const VehicleState& last) {
  sim::UavState state;
  state.time_s = last.time_s;
  state.position_m = last.position_m;
  state.velocity_mps = last.velocity_mps;
  state.yaw_rad = last.yaw_rad;
  RETURN_IF_ERROR(Place(state));
  reference_ = HoldReference(uav_->pose());
  next_depth_s_ = last.time_s;  // a frame at once
  return absl::OkStatus();
}

absl::Status SimVehicle::Advance(double dt_s) { return uav_->Step(dt_s, reference_(uav_->time_s() + dt_s)); }

absl::StatusOr<std::vector<DepthFrame>> SimVehicle::TakeFrames() {
  std::vector<DepthFrame> frames;
  const double now = uav_->time_s();
  if (now < next_depth_s_ - 1e-9) return frames;
  auto frame = world_->RenderDepth(o_.depth_camera, CameraPoseInWorld(uav_->pose(), o_.depth_pitch_rad));
  if (!frame.ok()) return frame.status();
  frames.push_back(std::move(*frame));
  next_depth_s_ = std::max(next_depth_s_ + o_.depth_period_s, now + 0.5 * o_.depth_period_s);
  return frames;
}

absl::StatusOr<std::optional<ColorImage>> SimVehicle::Take(const Pose4& pose, bool pixels) {
  if (!pixels) return std::optional<ColorImage>();
  auto image = world_->RenderColor(o_.capture_camera, CameraPoseInWorld(pose, o_.capture_pitch_rad));
  if (!image.ok()) return image.status();
  return std::optional<ColorImage>(std::move(*image));
}

absl::StatusOr<std::unique_ptr<SimEvaluator>> SimEvaluator::Create(const sim::Renderer* world, const sim::Scene& scene,
                                                                   const PinholeCamera& capture_camera,
                                                                   const eval::CoverageOptions& coverage,
                                                                   const eval::PictureOptions& pictures) {
  auto evaluator = eval::CoverageEvaluator::Create(world, scene, capture_camera, coverage);
  if (!evaluator.ok()) return evaluator.status();
  return std::unique_ptr<SimEvaluator>(new SimEvaluator(world, scene, std::move(*evaluator), pictures));
}

void SimEvaluator::Report(double min_viewable_normal_z, JsonWriter* json) const {
  json->Add("coverage", coverage());
  // The same over the surface a capture view can see at <= 60 deg off its
  // normal (the planner's bound, core/camera.h: LowestViewableNormalZ): without
  // the undersides of eaves and canopies, which face the ground.
  const double min_nz = min_viewable_normal_z;
  int64_t viewable = 0, viewable_covered = 0;
  const PointCloud3f& samples = coverage_.samples();
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (samples.has_normals() && samples.normals[i].z() < min_nz) continue;
    ++viewable;
    viewable_covered += coverage_.covered()[i] ? 1 : 0;
  }
  json->Add("coverage_viewable", viewable > 0 ? static_cast<double>(viewable_covered) / viewable : 0.0);
  json->BeginObject("coverage_details");
  json->Add("viewable_samples", viewable).Add("viewable_min_normal_z", min_nz);
  const eval::CoverageOptions& co = coverage_.options();
  json->Add("definition",
        "share of ground-truth exterior surface samples seen by >= min_views captured images (in the frustum, "
        "within range, facing the camera within max_incidence_deg, unoccluded by ray cast) with two of them at "
        ">= min_triangulation_angle_deg");
  json->Add("samples", coverage_.total()).Add("covered", coverage_.covered_count());
  json->Add("seen_by_one_image", coverage_.seen_count()).Add("seen_share", coverage_.seen_share());
  json->Add("points_per_m2", co.points_per_m2).Add("min_views", co.min_views);
  json->Add("min_triangulation_angle_deg", co.min_triangulation_angle_rad * 180 / M_PI);
  json->Add("max_incidence_deg", co.max_incidence_angle_rad * 180 / M_PI);
  json->Add("min_range_m", co.min_range_m).Add("max_range_m", co.max_range_m);
  json->EndObject();
}

absl::Status SimEvaluator::WritePictures(const std::vector<Eigen::Vector3d>& path_m,
                                         const std::vector<Eigen::Vector3d>& captures_m, const std::string& caption,
                                         const std::string& folder) {
  absl::Status first = eval::WritePathPictures(*world_, scene_, path_m, captures_m, caption, folder, pictures_);
  absl::Status second = eval::WriteCoveragePictures(*world_, scene_, coverage_, caption, folder, pictures_);
  return first.ok() ? second : first;
}

v1::MissionConfig MissionConfigForScene(const sim::Scene& scene, v1::MissionConfig base, double margin_xy_m,
                                        double margin_z_m) {
  return MissionConfigForTarget(scene.target_bounds, std::move(base), margin_xy_m, margin_z_m);
}

absl::StatusOr<v1::CoveragePlan> PlanOfflineForScene(const sim::Scene& scene, const v1::MissionConfig& config,
                                                     const OfflineFlightOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  auto world = sim::Renderer::Create(scene);
  if (!world.ok()) return world.status();
  // Occupancy: the whole mesh, densely enough that its voxels leave no gaps.
  sim::SurfaceSamplingOptions dense;
  dense.points_per_m2 = 1.0 / std::pow(0.4 * options.map_resolution_m, 2);
  dense.seed = options.seed;
  auto all = sim::SampleSurface(scene.target, dense);
  if (!all.ok()) return all.status();
  // What to cover: the exterior surface, as the mission's coverage measures it.
  sim::SurfaceSamplingOptions sampling;
  sampling.points_per_m2 = options.surface_density_per_m2;
  sampling.seed = options.seed;
  auto surface = sim::SampleExteriorSurface(*world, scene.target, sampling);
  if (!surface.ok()) return surface.status();
  return PlanOfflineForSurface(all->points_m, std::move(*surface), absl::StrCat("mesh of ", scene.name), config,
                               options);
}

absl::StatusOr<MissionResult> RunMission(const sim::Scene& scene, const MissionOptions& options,
                                         MissionServices* services) {
  if (services == nullptr) return absl::InvalidArgumentError("RunMission: no services");
  RETURN_IF_ERROR(options.Validate());
  RETURN_IF_ERROR(ValidateMissionConfig(options.config, "config"));
  const v1::MissionConfig config = MissionConfigAsFlown(options);

  auto renderer = sim::Renderer::Create(scene);
  if (!renderer.ok()) return renderer.status();
  const sim::Renderer world = std::move(*renderer);

  const SimVehicle::Options drone = SimVehicle::OptionsFor(config, options);
  // The start: on the ground, in front of the building, facing it.
  const Pose4 start =
      options.start_pose ? *options.start_pose
                         : MissionStartPose(config, options.start_azimuth_rad, options.start_standoff_m);
  auto vehicle = SimVehicle::Create(&world, drone, start);
  if (!vehicle.ok()) return vehicle.status();
  auto evaluator = SimEvaluator::Create(&world, scene, drone.capture_camera, options.coverage, options.pictures);
  if (!evaluator.ok()) return evaluator.status();

  MissionPlatform platform;
  platform.world = scene.name;
  platform.vehicle = vehicle->get();
  platform.clock = vehicle->get();
  platform.depth = vehicle->get();
  platform.camera = vehicle->get();
  platform.evaluator = evaluator->get();
  return FlyMission(platform, options, services);
}

}  // namespace predrecon::client
