// The mission loop: sense, predict, plan, fly, capture; then the report.
#include "client/mission.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <tuple>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "client/services.h"
#include "client/trajectory_follower.h"
#include "core/camera.h"
#include "core/depth_integrator.h"
#include "core/point_cloud_io.h"
#include "core/proto_convert.h"
#include "core/recorded_mission.h"
#include "core/snapshot_codec.h"
#include "core/status_macros.h"
#include "core/validation.h"
#include "core/voxel_map.h"
#include "sim/renderer.h"
#include "sim/uav.h"

namespace predrecon::client {
namespace {

// The report's name of a plan's MapCacheOutcome.
const char* MapCacheName(v1::MapCacheOutcome outcome) {
  switch (outcome) {
    case v1::MAP_CACHE_MISS: return "miss";
    case v1::MAP_CACHE_UPDATED: return "updated";
    case v1::MAP_CACHE_REUSED: return "reused";
    case v1::MAP_CACHE_OFF: return "off";
    default: return "unknown";
  }
}

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  if (!(in >> a >> b >> c)) return "unknown";
  return absl::StrCat(a, " ", b, " ", c);
}

constexpr double kPredictionCell_m = 0.5;

int64_t CellKey(const Eigen::Vector3i& c) {
  return (int64_t{c.x()} & 0x1FFFFF) | ((int64_t{c.y()} & 0x1FFFFF) << 21) | ((int64_t{c.z()} & 0x1FFFFF) << 42);
}

Eigen::Vector3i CellOf(const Eigen::Vector3f& p) {
  return (p / static_cast<float>(kPredictionCell_m)).array().floor().cast<int>();
}

absl::flat_hash_set<int64_t> Cells(const PointCloud3f& cloud) {
  absl::flat_hash_set<int64_t> cells;
  for (const auto& p : cloud.points_m) cells.insert(CellKey(CellOf(p)));
  return cells;
}

// Share of `cloud`'s points with no point of `cells` in their cell or a neighbouring one.
double UnmatchedShare(const PointCloud3f& cloud, const absl::flat_hash_set<int64_t>& cells) {
  if (cloud.empty()) return 0.0;
  int64_t unmatched = 0;
  for (const auto& p : cloud.points_m) {
    const Eigen::Vector3i c = CellOf(p);
    bool near = false;
    for (int dz = -1; dz <= 1 && !near; ++dz)
      for (int dy = -1; dy <= 1 && !near; ++dy)
        for (int dx = -1; dx <= 1 && !near; ++dx) near = cells.contains(CellKey(c + Eigen::Vector3i(dx, dy, dz)));
    if (!near) ++unmatched;
  }
  return static_cast<double>(unmatched) / cloud.size();
}

const char* PlanStatusName(v1::PlanStatus s) {
  switch (s) {
    case v1::PLAN_STATUS_OK: return "OK";
    case v1::PLAN_STATUS_APPROXIMATE: return "APPROXIMATE";
    case v1::PLAN_STATUS_COMPLETE: return "COMPLETE";
    case v1::PLAN_STATUS_NO_PATH: return "NO_PATH";
    default: return "UNSPECIFIED";
  }
}

bool HasTrajectory(const v1::Trajectory& t) { return t.sample_yaws_rad_size() > 0 || t.control_points_m_size() > 0; }

class Mission {
 public:
  Mission(const sim::Scene& scene, MissionOptions options, MissionServices* services)
      : scene_(scene), o_(std::move(options)), services_(services), capture_policy_(o_.capture) {}

  absl::StatusOr<MissionResult> Run() {
    wall_start_ = Clock::now();
    load_start_ = LoadAverage();
    RETURN_IF_ERROR(Setup());
    Log(absl::StrCat("scene ", scene_.name, ", planner ", services_->planner_endpoint(), ", spm ",
                     services_->spm_endpoint(), ", output ", o_.out_dir));
    absl::Status flown = o_.plan ? FlyPlan() : o_.resume ? Resume() : TakeOff();
    if (flown.ok()) flown = Loop();
    if (!flown.ok()) stop_reason_ = absl::StrCat("error: ", flown.message());
    absl::Status written = Finish();
    if (!flown.ok()) return flown;
    if (!written.ok()) return written;
    return result_;
  }

 private:
  enum class RefKind { kTakeoff, kTrajectory, kHover };
  enum class SpmState { kUnknown, kActive, kRetry, kOff };

  double now() const { return uav_->time_s(); }

  void Log(const std::string& line) {
    const std::string text = absl::StrCat("[fly] ", line);
    if (o_.log) {
      o_.log(text);
    } else {
      std::cout << text << std::endl;
    }
  }

  // --- Set-up ---------------------------------------------------------------

  absl::Status Setup() {
    RETURN_IF_ERROR(o_.Validate());
    config_ = o_.config;
    RETURN_IF_ERROR(ValidateMissionConfig(config_, "config"));
    std::error_code ec;
    std::filesystem::create_directories(o_.out_dir, ec);
    if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", o_.out_dir, ": ", ec.message()));
    if (!o_.resume) RemoveStaleOutputs();

    const v1::CameraModel& cap = config_.capture_camera();
    config_.mutable_capture_camera()->set_width_px(o_.capture.width_px);
    config_.mutable_capture_camera()->set_height_px(o_.capture.height_px);
    capture_camera_ = PinholeCamera::FromFov(o_.capture.width_px, o_.capture.height_px, cap.hfov_rad(), cap.vfov_rad(),
                                             cap.min_range_m(), cap.max_range_m());
    capture_pitch_ = cap.pitch_rad();
    if (o_.depth_fov_from_capture) {
      v1::CameraModel* depth = config_.mutable_depth_camera();
      depth->set_hfov_rad(cap.hfov_rad());
      depth->set_vfov_rad(cap.vfov_rad());
      depth->set_pitch_rad(cap.pitch_rad());
      // Square pixels at the configured width.
      depth->set_height_px(static_cast<uint32_t>(std::max(
          1.0, std::round(depth->width_px() * std::tan(0.5 * cap.vfov_rad()) / std::tan(0.5 * cap.hfov_rad())))));
    }
    depth_camera_ = PinholeCamera::FromProto(config_.depth_camera());
    depth_pitch_ = config_.depth_camera().pitch_rad();

    auto renderer = sim::Renderer::Create(scene_);
    if (!renderer.ok()) return renderer.status();
    renderer_ = std::make_unique<sim::Renderer>(std::move(*renderer));

    VoxelMapOptions map_options;
    map_options.resolution_m = o_.map_resolution_m;
    map_options.bounds_m = MissionMapBounds(config_, o_.map_margin_m);
    auto map = VoxelMap::Create(map_options);
    if (!map.ok()) return map.status();
    map_ = std::make_unique<VoxelMap>(std::move(*map));
    DepthIntegratorOptions integrator_options;
    integrator_options.pixel_stride = o_.depth_pixel_stride;
    integrator_ = std::make_unique<DepthIntegrator>(integrator_options);

    auto coverage = CoverageEvaluator::Create(renderer_.get(), scene_, capture_camera_, o_.coverage);
    if (!coverage.ok()) return coverage.status();
    coverage_ = std::make_unique<CoverageEvaluator>(std::move(*coverage));
    if (o_.resume) return absl::OkStatus();  // the rest comes from what the interrupted run wrote (Resume)
    auto dataset = DatasetWriter::Create(o_.out_dir, capture_camera_, capture_pitch_, o_.capture.write_images);
    if (!dataset.ok()) return dataset.status();
    dataset_ = std::make_unique<DatasetWriter>(std::move(*dataset));

    if (o_.record) {
      v1::RecordedMissionHeader header;
      header.set_format_version(1);
      header.set_drone_id(o_.drone_id);
      header.set_scene(scene_.name);
      header.set_method(absl::StrCat(MethodName(), ": hierarchical (planner ", services_->planner_endpoint(), ")"));
      header.set_created_unix_ms(absl::ToUnixMillis(absl::Now()));
      header.set_writer("predrecon-fly 0.1.0");
      *header.mutable_config() = config_;
      auto writer = RecordedMissionWriter::Create(o_.out_dir + "/mission.prmission", header);
      if (!writer.ok()) return writer.status();
      recorder_ = std::move(*writer);
    }
    RETURN_IF_ERROR(OpenLogs(kTrajectoryHeader, ""));

    // The start: on the ground, in front of the building, facing it.
    const Pose4 start = o_.start_pose ? *o_.start_pose : MissionStartPose(config_, o_.start_azimuth_rad, o_.start_standoff_m);
    if (!map_->InMap(start.position_m)) {
      return absl::InvalidArgumentError(absl::StrCat("start position (", start.position_m.x(), ", ",
                                                     start.position_m.y(), ", ", start.position_m.z(),
                                                     ") is outside the flight bounds"));
    }
    sim::UavState state;
    state.position_m = start.position_m;
    state.yaw_rad = start.yaw_rad;
    return CreateUav(state);
  }

  static constexpr char kTrajectoryHeader[] = "time_s,x_m,y_m,z_m,yaw_rad,vx_mps,vy_mps,vz_mps,cycle,phase\n";
  static constexpr char kCollisionsHeader[] = "time_s,x_m,y_m,z_m,with\n";

  // trajectory.csv and collisions.csv, written from `trajectory` and
  // `collisions` (whole files: the header and any rows kept from an
  // interrupted run), then appended to and flushed row by row.
  absl::Status OpenLogs(const std::string& trajectory, const std::string& collisions) {
    for (const auto& [stream, name, content] :
         {std::tuple<std::ofstream*, const char*, std::string>{&trajectory_csv_, "trajectory.csv", trajectory},
          {&collisions_csv_, "collisions.csv", collisions.empty() ? kCollisionsHeader : collisions}}) {
      const std::string path = absl::StrCat(o_.out_dir, "/", name);
      RETURN_IF_ERROR(sim::WriteFileAtomically(path, content.data(), content.size()));
      stream->open(path, std::ios::app);
      if (!*stream) return absl::UnavailableError(absl::StrCat("cannot write ", path));
    }
    if (o_.prediction_every > 0) {
      std::error_code ec;
      std::filesystem::create_directories(o_.out_dir + "/predictions", ec);
      if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", o_.out_dir, "/predictions"));
    }
    return absl::OkStatus();
  }

  absl::Status CreateUav(const sim::UavState& state) {
    sim::UavLimits limits;
    limits.v_max_mps = config_.limits().max_velocity_mps();
    limits.a_max_mps2 = config_.limits().max_acceleration_mps2();
    limits.yaw_rate_max_radps = config_.limits().max_yaw_rate_radps();
    auto uav = sim::Uav::Create(state, limits, renderer_.get());
    if (!uav.ok()) return uav.status();
    uav_ = std::make_unique<sim::Uav>(std::move(*uav));
    last_position_ = state.position_m;
    return absl::OkStatus();
  }

  // Images and predictions of an earlier mission in the same folder (our own
  // file names only), so the folder describes this mission alone.
  void RemoveStaleOutputs() {
    std::error_code ec;
    for (const auto& [folder, prefix, ext] : {std::tuple<std::string, std::string, std::string>{"images", "", ".png"},
                                              {"predictions", "prediction_", ".ply"}}) {
      const std::filesystem::path dir = std::filesystem::path(o_.out_dir) / folder;
      if (!std::filesystem::is_directory(dir, ec)) continue;
      for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        const bool ours = entry.is_regular_file(ec) && entry.path().extension() == ext &&
                          name.rfind(prefix, 0) == 0 &&
                          (!prefix.empty() || std::all_of(name.begin(), name.end() - ext.size(), ::isdigit));
        if (ours) std::filesystem::remove(entry.path(), ec);
      }
    }
  }

  // --- Take-off -------------------------------------------------------------

  absl::Status TakeOff() {
    const Bounds3d target = FromProto(config_.target_bounds());
    const double min_h = config_.ground_height_m() + config_.min_height_m();
    double h = o_.takeoff_height_m > 0 ? o_.takeoff_height_m
                                       : std::clamp(config_.ground_height_m() + 0.4 * target.sizes().z(), min_h + 0.5,
                                                    config_.ground_height_m() + 6.0);
    h = std::min(h, FromProto(config_.flight_bounds()).max().z() - 1.0);
    const Pose4 start = uav_->pose();
    std::vector<sim::TimedPose> poses;
    double t = now();
    poses.push_back({t, start});
    Pose4 up = start;
    up.position_m.z() = h;
    t += std::max(0.5, std::abs(h - start.position_m.z()) / (0.6 * uav_->limits().v_max_mps));
    poses.push_back({t, up});
    // The yaw sweep: to one side, to the other, back, in steps of at most 1 rad.
    const double rate = 0.8 * uav_->limits().yaw_rate_max_radps;
    const double half = 0.5 * o_.initial_look_rad;
    double yaw = start.yaw_rad;
    for (double target_offset : {half, -half, 0.0}) {
      const double goal = start.yaw_rad + target_offset;
      while (std::abs(goal - yaw) > 1e-9) {
        const double step = std::clamp(goal - yaw, -1.0, 1.0);
        yaw += step;
        t += std::abs(step) / rate;
        Pose4 p = up;
        p.yaw_rad = NormalizeAngle(yaw);
        poses.push_back({t, p});
      }
    }
    Log(absl::StrFormat("take-off to %.1f m and a %.0f deg look at the building", h, o_.initial_look_rad * 180 / M_PI));
    Eigen::Vector3d goal = up.position_m;
    if (o_.orbit_first) goal = AppendOrbit(&poses, &t);
    auto reference = sim::MakeReference(std::move(poses));
    if (!reference.ok()) return reference.status();
    ref_ = std::move(*reference);
    ref_kind_ = RefKind::kTakeoff;
    ref_end_s_ = t + 0.5;
    ref_goal_ = goal;
    RETURN_IF_ERROR(Sense());  // the first frame, on the ground
    return Advance(ref_end_s_ - now());
  }

  // The trajectory becomes the reference from now on; returns its length.
  double Follow(TrajectoryReference trajectory) {
    auto shared = std::make_shared<TrajectoryReference>(std::move(trajectory));
    ref_ = [shared](double t) { return shared->At(t); };
    ref_kind_ = RefKind::kTrajectory;
    ref_end_s_ = shared->end_time_s();
    ref_goal_ = shared->final_position_m();
    planned_length_m_ += shared->length_m();
    return shared->length_m();
  }

  // An offline plan (MissionOptions::plan): its trajectory from now on, no planning.
  absl::Status FlyPlan() {
    spm_state_ = SpmState::kOff;
    v1::Trajectory t = *o_.plan;
    t.set_start_time_s(now());
    auto trajectory = TrajectoryReference::Create(t);
    if (!trajectory.ok()) return trajectory.status();
    const double length_m = Follow(std::move(*trajectory));
    Log(absl::StrFormat("flying the offline plan: %.1f m, %.0f s", length_m, t.duration_s()));
    return Sense();  // the first frame, on the ground
  }

  // --- Resume (MissionOptions::resume) ----------------------------------------

  // Goes on with the mission an interrupted run (a crash, a kill) left in
  // out_dir: its recording (the planner's mission state, the last map the
  // planner got, the prediction), its manifest and images, trajectory.csv
  // and collisions.csv, each up to its last whole record. The drone held its
  // position when the client died (what an autopilot does when its offboard
  // link goes quiet): it goes on from the last trajectory row, at rest, and
  // plans at once. The depth frames after the last plan are not in the map
  // any more; the drone sees that space again.
  absl::Status Resume() {
    const std::string& dir = o_.out_dir;
    // The images: every manifest row whose image is there, once.
    auto rows = ReadManifest(dir + "/manifest.csv", /*drop_torn_tail=*/true);
    if (!rows.ok()) return absl::FailedPreconditionError(absl::StrCat("resume: ", rows.status().message()));
    auto dataset = DatasetWriter::Resume(dir, capture_camera_, capture_pitch_, o_.capture.write_images, *rows);
    if (!dataset.ok()) return absl::Status(dataset.status().code(), absl::StrCat("resume: ", dataset.status().message()));
    dataset_ = std::make_unique<DatasetWriter>(std::move(*dataset));

    // The flight so far: trajectory.csv (path, last pose, earlier resumes) and collisions.csv.
    std::string trajectory = kTrajectoryHeader, collisions;
    std::optional<sim::UavState> last;
    std::vector<double> row_times;
    {
      std::ifstream in(dir + "/trajectory.csv");
      if (!in) return absl::FailedPreconditionError(absl::StrCat("resume: cannot read ", dir, "/trajectory.csv"));
      std::string line;
      for (int n = 1; std::getline(in, line); ++n) {
        if (in.eof()) break;  // no newline after it: cut short
        if (n == 1 || line.empty()) continue;
        std::vector<std::string> f = absl::StrSplit(line, ',');
        double v[8];
        bool ok = f.size() == 10;
        for (int k = 0; ok && k < 8; ++k) ok = absl::SimpleAtod(f[k], &v[k]);
        if (!ok) return absl::DataLossError(absl::StrCat("resume: ", dir, "/trajectory.csv:", n, ": not a row"));
        sim::UavState row;
        row.time_s = v[0];
        row.position_m = {v[1], v[2], v[3]};
        row.yaw_rad = v[4];
        if (last) path_length_ += (row.position_m - last->position_m).norm();
        if (f[9] == "resume") ++resumes_;
        last = row;
        path_points_.push_back(row.position_m);
        row_times.push_back(row.time_s);
        absl::StrAppend(&trajectory, line, "\n");
      }
    }
    if (!last) return absl::FailedPreconditionError(absl::StrCat("resume: ", dir, "/trajectory.csv has no row"));
    {
      std::ifstream in(dir + "/collisions.csv");
      std::string line;
      for (int n = 1; in && std::getline(in, line); ++n) {
        if (in.eof()) break;
        absl::StrAppend(&collisions, line, "\n");
        if (n == 1 || line.empty()) continue;
        std::vector<std::string> f = absl::StrSplit(line, ',');
        sim::Collision c;
        if (f.size() != 5 || !absl::SimpleAtod(f[0], &c.time_s) || !absl::SimpleAtod(f[1], &c.position_m.x()) ||
            !absl::SimpleAtod(f[2], &c.position_m.y()) || !absl::SimpleAtod(f[3], &c.position_m.z())) {
          return absl::DataLossError(absl::StrCat("resume: ", dir, "/collisions.csv:", n, ": not a row"));
        }
        c.is_ground = f[4] == "ground";
        collisions_.push_back(c);
      }
    }

    // The planning so far: the recording, up to its last whole cycle.
    std::vector<v1::RecordedPlanningCycle> cycles;
    if (o_.record) {
      v1::RecordedMissionHeader header;
      auto writer = RecordedMissionWriter::Resume(dir + "/mission.prmission", &header, &cycles);
      if (!writer.ok()) return absl::Status(writer.status().code(), absl::StrCat("resume: ", writer.status().message()));
      if (header.scene() != scene_.name || header.drone_id() != o_.drone_id) {
        return absl::InvalidArgumentError(absl::StrCat("resume: ", dir, " holds drone ", header.drone_id(), "'s mission on ",
                                                       header.scene(), ", not drone ", o_.drone_id, " on ", scene_.name));
      }
      if (header.config().SerializeAsString() != config_.SerializeAsString()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "resume: the mission config differs from the one ", dir, " was flown with (give the same flags as then)"));
      }
      recorder_ = std::move(*writer);
    }
    for (const v1::RecordedPlanningCycle& c : cycles) {
      ++(c.plan_request().mode() == v1::PLAN_MODE_COVERAGE ? coverage_cycles_ : exploration_cycles_);
      const v1::PlanResponse& r = c.plan_response();
      if (r.status() == v1::PLAN_STATUS_NO_PATH) ++no_path_cycles_;
      if (!c.has_plan_response() || r.status() == v1::PLAN_STATUS_NO_PATH) ++failed_cycles_;
    }
    if (!cycles.empty()) {
      const v1::RecordedPlanningCycle& c = cycles.back();
      cycles_ = static_cast<int>(c.cycle()) + 1;
      mission_state_ = c.plan_response().state();
      last_global_direction_ = c.plan_request().last_global_direction();
      if (c.plan_response().status() == v1::PLAN_STATUS_OK) last_global_direction_ = c.plan_response().global_direction();
      auto content = DecodeSnapshot(c.plan_request().map());
      if (!content.ok()) return absl::DataLossError(absl::StrCat("resume: the last map: ", content.status().message()));
      auto map = VoxelMap::FromSnapshotContent(*content, map_->options());
      if (!map.ok()) return absl::DataLossError(absl::StrCat("resume: the last map: ", map.status().message()));
      *map_ = std::move(*map);
      if (c.has_predict_response() && c.predict_response().has_predicted_surface()) {
        auto cloud = FromProto(c.predict_response().predicted_surface(), "predicted_surface");
        if (cloud.ok() && !cloud->empty()) {
          last_predict_request_ = c.predict_request();
          last_prediction_ = c.predict_response();
          prediction_cloud_ = std::move(*cloud);
          plan_prediction_cells_ = Cells(prediction_cloud_);
          have_prediction_ = true;
        }
      }
    }

    // Coverage and the timeline again, image by image.
    const double t_end = std::max(last->time_s, dataset_->images().empty() ? 0.0 : dataset_->images().back().time_s);
    std::size_t next_image = 0, next_row = 0;
    double path_at_row = 0.0;
    const auto add_images_until = [&](double t) {
      for (; next_image < dataset_->images().size() && dataset_->images()[next_image].time_s <= t + 1e-9; ++next_image) {
        const CapturedImage& image = dataset_->images()[next_image];
        coverage_->AddView(image.T_W_C);
        capture_points_.push_back(image.pose.position_m);
        capture_policy_.Taken(image.time_s, image.pose);
      }
    };
    for (double t = 0.0; t <= t_end + 1e-9; t += o_.timeline_period_s) {
      add_images_until(t);
      for (; next_row + 1 < path_points_.size() && row_times[next_row + 1] <= t + 1e-9; ++next_row) {
        path_at_row += (path_points_[next_row + 1] - path_points_[next_row]).norm();
      }
      timeline_.push_back({t, path_at_row, coverage_->coverage(),
                           static_cast<int64_t>(next_image)});
      next_timeline_s_ = t + o_.timeline_period_s;
    }
    add_images_until(t_end);

    // The drone at rest where it was last seen, planning at once.
    sim::UavState state = *last;
    state.time_s = t_end;
    state.velocity_mps.setZero();
    RETURN_IF_ERROR(CreateUav(state));
    RETURN_IF_ERROR(OpenLogs(trajectory, collisions));
    ++resumes_;
    trajectory_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%.5f,0,0,0,%d,resume\n", t_end, state.position_m.x(),
                                       state.position_m.y(), state.position_m.z(), state.yaw_rad, cycles_);
    trajectory_csv_.flush();
    Hover(0.0);
    resume_pending_ = true;
    next_depth_s_ = next_predict_s_ = next_progress_s_ = t_end;
    next_row_s_ = t_end + o_.trajectory_period_s;
    last_cycle_s_ = last_progress_s_ = t_end;
    Log(absl::StrFormat("resuming the mission in %s at t %.1f s: %d images, %d planning cycles, path %.1f m, "
                        "coverage %.1f %%; the drone held its position at (%.2f, %.2f, %.2f)",
                        dir, t_end, static_cast<int>(dataset_->images().size()), cycles_, path_length_,
                        100.0 * coverage_->coverage(), state.position_m.x(), state.position_m.y(),
                        state.position_m.z()));
    return Sense();
  }

  // The plan flown to its end, or stopped by the safety monitor; else one step.
  absl::Status PlanStep() {
    if (ref_kind_ == RefKind::kHover) {
      stop_reason_ = "safety stop on the offline plan (it is not safe in this world)";
      stop_ = true;
      return absl::OkStatus();
    }
    if (now() >= ref_end_s_ + 0.5) {
      complete_ = true;
      stop_reason_ = "the offline plan is flown";
      return absl::OkStatus();
    }
    return Step(o_.sim_step_s);
  }

  // The predefined orbit (OrbitOptions) after the poses so far: a straight
  // climb or descent to the loop's nearest point, then once round. Returns
  // where it ends.
  Eigen::Vector3d AppendOrbit(std::vector<sim::TimedPose>* poses, double* t) {
    const Bounds3d target = FromProto(config_.target_bounds());
    const Bounds3d flight = FromProto(config_.flight_bounds());
    // Inside the flight bounds, 1 m clear of their sides.
    const double room = std::min({target.min().x() - flight.min().x(), flight.max().x() - target.max().x(),
                                  target.min().y() - flight.min().y(), flight.max().y() - target.max().y()});
    const double d = std::max(1.0, std::min(o_.orbit.standoff_m, room - 1.0));
    const double z = std::clamp(config_.ground_height_m() + o_.orbit.height_share * target.sizes().z(),
                                config_.ground_height_m() + config_.min_height_m() + 0.5, flight.max().z() - 1.0);
    const double w = target.sizes().x(), l = target.sizes().y();
    const double x0 = target.min().x(), x1 = target.max().x(), y0 = target.min().y(), y1 = target.max().y();
    const double arc = 0.5 * M_PI * d;
    const double length = 2 * (w + l) + 4 * arc;
    // The loop by arc length from (x0, y0 - d), anticlockwise; yaw faces the footprint.
    auto at = [&](double s_m) -> Pose4 {
      s_m = std::fmod(std::fmod(s_m, length) + length, length);
      const double edges[4] = {w, l, w, l};
      const Eigen::Vector2d corners[4] = {{x1, y0}, {x1, y1}, {x0, y1}, {x0, y0}};
      const Eigen::Vector2d starts[4] = {{x0, y0 - d}, {x1 + d, y0}, {x1, y1 + d}, {x0 - d, y1}};
      const Eigen::Vector2d dirs[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
      Pose4 p;
      for (int k = 0; k < 4; ++k) {
        const double a0 = -0.5 * M_PI + 0.5 * M_PI * k;  // outward normal of edge k
        if (s_m <= edges[k]) {
          const Eigen::Vector2d xy = starts[k] + dirs[k] * s_m;
          p.position_m = {xy.x(), xy.y(), z};
          p.yaw_rad = NormalizeAngle(a0 + M_PI);
          return p;
        }
        s_m -= edges[k];
        if (s_m <= arc) {
          const double a = a0 + s_m / d;
          const Eigen::Vector2d xy = corners[k] + d * Eigen::Vector2d(std::cos(a), std::sin(a));
          p.position_m = {xy.x(), xy.y(), z};
          p.yaw_rad = NormalizeAngle(a + M_PI);
          return p;
        }
        s_m -= arc;
      }
      p.position_m = {x0, y0 - d, z};  // s_m == length up to rounding
      p.yaw_rad = 0.5 * M_PI;
      return p;
    };
    const Eigen::Vector3d from = poses->back().pose.position_m;
    double s0 = 0.0, best = 1e18;
    for (double s_m = 0.0; s_m < length; s_m += 0.25) {
      const double dist = (at(s_m).position_m - from).norm();
      if (dist < best) best = dist, s0 = s_m;
    }
    const double v = o_.orbit.speed_share * uav_->limits().v_max_mps;
    const double yaw_rate = 0.8 * uav_->limits().yaw_rate_max_radps;
    Pose4 last = poses->back().pose;
    auto add = [&](const Pose4& p) {
      const double dt = std::max({(p.position_m - last.position_m).norm() / v,
                                  std::abs(NormalizeAngle(p.yaw_rad - last.yaw_rad)) / yaw_rate, 1e-3});
      *t += dt;
      poses->push_back({*t, p});
      last = p;
    };
    add(at(s0));
    const double step = 0.5;
    for (double s_m = step; s_m <= length + 1e-9; s_m += step) add(at(s0 + s_m));
    Log(absl::StrFormat("predefined orbit: %.0f m at %.1f m from the building's footprint, %.1f m high", length, d, z));
    return last.position_m;
  }

  // --- Flight and sensing -----------------------------------------------------

  absl::Status Advance(double duration_s) {
    const double end = now() + duration_s;
    while (now() < end - 1e-9) {
      const double dt = std::min(o_.sim_step_s, end - now());
      if (dt < 1e-6) break;
      RETURN_IF_ERROR(Step(dt));
    }
    return absl::OkStatus();
  }

  absl::Status Step(double dt) {
    const Eigen::Vector3d v_before = uav_->state().velocity_mps;
    RETURN_IF_ERROR(uav_->Step(dt, ref_(now() + dt)));
    acceleration_ = (uav_->state().velocity_mps - v_before) / dt;
    path_length_ += (uav_->state().position_m - last_position_).norm();
    last_position_ = uav_->state().position_m;
    if (uav_->collision_count() > reported_collisions_) {
      reported_collisions_ = uav_->collision_count();
      const sim::Collision& c = uav_->collisions().back();
      collisions_.push_back(c);
      collisions_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%s\n", c.time_s, c.position_m.x(), c.position_m.y(),
                                         c.position_m.z(), c.is_ground ? "ground" : "building");
      collisions_csv_.flush();
      Log(absl::StrFormat("collision at t %.2f s at (%.2f, %.2f, %.2f) with the %s", c.time_s, c.position_m.x(),
                          c.position_m.y(), c.position_m.z(), c.is_ground ? "ground" : "building"));
    }
    return Sense();
  }

  absl::Status Sense() {
    const Pose4 pose = uav_->pose();
    if (now() >= next_depth_s_ - 1e-9) {
      RETURN_IF_ERROR(Depth(pose));
      next_depth_s_ = std::max(next_depth_s_ + o_.depth_period_s, now() + 0.5 * o_.depth_period_s);
    }
    if (capture_policy_.ShouldCapture(now(), pose)) RETURN_IF_ERROR(Capture(pose));
    if (now() >= next_row_s_ - 1e-9) {
      const auto& s = uav_->state();
      const char* phase = ref_kind_ == RefKind::kTakeoff ? "takeoff" : ref_kind_ == RefKind::kHover ? "hover" : "plan";
      trajectory_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%.5f,%.4f,%.4f,%.4f,%d,%s\n", now(), s.position_m.x(),
                                         s.position_m.y(), s.position_m.z(), s.yaw_rad, s.velocity_mps.x(),
                                         s.velocity_mps.y(), s.velocity_mps.z(), cycles_, phase);
      trajectory_csv_.flush();  // a crash loses no row (predrecon-fly --resume reads them)
      path_points_.push_back(s.position_m);
      next_row_s_ = std::max(next_row_s_ + o_.trajectory_period_s, now() + 0.5 * o_.trajectory_period_s);
    }
    if (now() >= next_timeline_s_ - 1e-9) {
      timeline_.push_back({now(), path_length_, coverage_->coverage(), static_cast<int64_t>(dataset_->images().size())});
      next_timeline_s_ = std::max(next_timeline_s_ + o_.timeline_period_s, now() + 0.5 * o_.timeline_period_s);
    }
    if (o_.progress_period_s > 0 && now() >= next_progress_s_ - 1e-9) {
      Progress();
      next_progress_s_ = std::max(next_progress_s_ + o_.progress_period_s, now() + 0.5 * o_.progress_period_s);
    }
    return absl::OkStatus();
  }

  absl::Status Depth(const Pose4& pose) {
    auto t0 = Clock::now();
    auto frame = renderer_->RenderDepth(depth_camera_, CameraPoseInWorld(pose, depth_pitch_));
    if (!frame.ok()) return frame.status();
    stats_.Add("depth_render", MsSince(t0));
    t0 = Clock::now();
    RETURN_IF_ERROR(integrator_->Integrate(*frame, map_.get()));
    stats_.Add("integrate", MsSince(t0));
    ++depth_frames_;
    if (ref_kind_ == RefKind::kTrajectory && o_.safety.horizon_s > 0) CheckAhead();
    return absl::OkStatus();
  }

  // The safety monitor: the next seconds of the trajectory against the map
  // as it is now. When they are no longer safe, brake within the limits, hold
  // where the drone comes to rest and replan from there.
  void CheckAhead() {
    const double from = now();
    const double to = std::min(ref_end_s_, from + o_.safety.horizon_s);
    const sim::Reference& ref = ref_;
    const std::optional<Hazard> hazard =
        FirstHazard(*map_, [&ref](double t) { return ref(t).position_m; }, from, to, o_.safety);
    if (!hazard) return;
    ++safety_stops_;
    const sim::UavState& s = uav_->state();
    Eigen::Vector3d hold = StoppingPoint(s.position_m, s.velocity_mps, uav_->limits().a_max_mps2);
    const auto at = [](const Eigen::Vector3d& p) { return [p](double) { return p; }; };
    if (FirstHazard(*map_, at(hold), 0.0, 0.0, o_.safety)) hold = s.position_m;
    const double yaw = s.yaw_rad;
    ref_ = [hold, yaw](double) {
      sim::ReferencePoint r;
      r.position_m = hold;
      r.yaw_rad = yaw;
      return r;
    };
    ref_kind_ = RefKind::kHover;
    const double brake_s = s.velocity_mps.norm() / uav_->limits().a_max_mps2;
    hover_until_s_ = now() + brake_s + 0.2;
    ref_goal_ = hold;
    Log(absl::StrFormat("safety stop at t %.1f s: the trajectory comes within %.2f m of the map's surface at "
                        "(%.2f, %.2f, %.2f) in %.1f s; braking, holding and replanning",
                        now(), (hazard->position_m - hazard->obstacle_m).norm(), hazard->obstacle_m.x(),
                        hazard->obstacle_m.y(), hazard->obstacle_m.z(), hazard->time_s - now()));
  }

  absl::Status Capture(const Pose4& pose) {
    const Eigen::Isometry3d T_W_C = CameraPoseInWorld(pose, capture_pitch_);
    std::optional<sim::ColorImage> image;
    if (o_.capture.write_images) {
      const auto t0 = Clock::now();
      auto rendered = renderer_->RenderColor(capture_camera_, T_W_C);
      if (!rendered.ok()) return rendered.status();
      image = std::move(*rendered);
      stats_.Add("capture_render", MsSince(t0));
    }
    auto t0 = Clock::now();
    auto added = dataset_->Add(now(), pose, image ? &*image : nullptr);
    if (!added.ok()) return added.status();
    if (o_.capture.write_images) stats_.Add("capture_write", MsSince(t0));
    t0 = Clock::now();
    coverage_->AddView(T_W_C);
    stats_.Add("coverage_update", MsSince(t0));
    capture_policy_.Taken(now(), pose);
    capture_points_.push_back(pose.position_m);
    return absl::OkStatus();
  }

  void Progress() {
    const char* what = ref_kind_ == RefKind::kTakeoff ? "take-off"
                       : ref_kind_ == RefKind::kHover ? "hovering"
                       : o_.plan                      ? "offline plan"
                       : have_prediction_             ? "covering"
                                                      : "exploring";
    Log(absl::StrFormat("t %6.1f s | path %6.1f m | images %4d | coverage %5.1f %% | cycle %3d | %s | wall %.0f s",
                        now(), path_length_, static_cast<int>(dataset_->images().size()), 100.0 * coverage_->coverage(),
                        cycles_, what, MsSince(wall_start_) / 1000.0));
  }

  // --- The loop ---------------------------------------------------------------

  absl::Status Loop() {
    while (!complete_ && !stop_) {
      if (std::string reason = BudgetExhausted(); !reason.empty()) {
        stop_reason_ = reason;
        return absl::OkStatus();
      }
      if (o_.plan) {
        RETURN_IF_ERROR(PlanStep());
        continue;
      }
      if (SpmWanted() && now() >= next_predict_s_ - 1e-9) {
        RETURN_IF_ERROR(Predict());
        continue;
      }
      if (std::string trigger = ReplanTrigger(); !trigger.empty()) {
        ++triggers_[trigger];
        RETURN_IF_ERROR(Cycle());
        continue;
      }
      RETURN_IF_ERROR(Step(o_.sim_step_s));
    }
    return absl::OkStatus();
  }

  std::string BudgetExhausted() const {
    if (now() >= o_.max_flight_time_s) {
      return absl::StrFormat("flight-time budget used up (%.0f s)", o_.max_flight_time_s);
    }
    if (o_.max_path_length_m > 0 && path_length_ >= o_.max_path_length_m) {
      return absl::StrFormat("path-length budget used up (%.0f m)", o_.max_path_length_m);
    }
    if (o_.max_wall_time_s > 0 && MsSince(wall_start_) / 1000.0 >= o_.max_wall_time_s) {
      return absl::StrFormat("wall-time budget used up (%.0f s)", o_.max_wall_time_s);
    }
    if (o_.max_cycles > 0 && cycles_ >= o_.max_cycles) return absl::StrCat("planning-cycle budget used up (", o_.max_cycles, ")");
    if (o_.max_stall_s > 0 && best_uncovered_ >= 0 && now() - last_progress_s_ >= o_.max_stall_s) {
      return absl::StrFormat(
          "no progress for %.0f s: the planner's uncovered surface did not shrink below %.0f points and its covered "
          "surface did not grow beyond %.0f voxels (+0.5 %%)",
          o_.max_stall_s, best_uncovered_, best_covered_);
    }
    if (outage_start_ && MsSince(*outage_start_) / 1000.0 >= o_.planner_outage_s) {
      return absl::StrFormat(
          "the planner could not be reached for %.0f s of wall time (%d retries; last: %s): the drone holds its "
          "position and the mission ends",
          MsSince(*outage_start_) / 1000.0, outage_retries_, outage_error_);
    }
    if (o_.max_failed_cycles > 0 && failed_in_row_ >= o_.max_failed_cycles) {
      return absl::StrCat(failed_in_row_, " planning cycles in a row without a trajectory (last: ", last_failure_, ")");
    }
    return "";
  }

  std::string ReplanTrigger() const {
    switch (ref_kind_) {
      case RefKind::kTakeoff:
        return now() >= ref_end_s_ - 1e-9 ? "initial" : "";
      case RefKind::kHover:
        if (resume_pending_) return "resume";
        return now() >= hover_until_s_ - 1e-9 ? "after_hover" : "";
      case RefKind::kTrajectory:
        if (prediction_changed_) return "prediction_changed";
        if (now() >= ref_end_s_ && (uav_->state().position_m - ref_goal_).norm() <= o_.goal_reached_m) {
          return "goal_reached";
        }
        if (now() >= ref_end_s_ + 2.0) return "goal_timeout";
        if (now() - last_cycle_s_ >= o_.replan_period_s - 1e-9) return "period";
        return "";
    }
    return "";
  }

  bool SpmWanted() const { return spm_state_ != SpmState::kOff; }

  // --- Prediction -------------------------------------------------------------

  absl::Status Predict() {
    next_predict_s_ = now() + o_.predict_period_s;
    const Bounds3d target = FromProto(config_.target_bounds());
    const Bounds3d near_target(target.min() - Eigen::Vector3d::Constant(1.0), target.max() + Eigen::Vector3d::Constant(1.0));
    PointCloud3f surface;
    for (const Eigen::Vector3f& p : map_->SurfacePoints(false).points_m) {
      if (p.z() > config_.ground_height_m() + 0.3 && near_target.contains(p.cast<double>())) surface.points_m.push_back(p);
    }
    if (surface.size() < 64) return absl::OkStatus();  // too little seen yet
    surface = Downsample(surface, static_cast<std::size_t>(o_.spm_input_points), predictions_);
    if (o_.prior != PriorSource::kPredicted) return UseMapAsPrior(std::move(surface));
    v1::PredictRequest request;
    request.set_drone_id(o_.drone_id);
    request.set_request_id(absl::StrCat("predict-", predictions_));
    *request.mutable_partial_surface() = ToProto(surface);
    *request.mutable_pose() = ToProto(uav_->pose());
    const auto t0 = Clock::now();
    absl::StatusOr<v1::PredictResponse> response =
        services_->Predict(request, absl::Milliseconds(1000.0 * o_.predict_timeout_s));
    const double ms = MsSince(t0);
    stats_.Add("spm_rpc", ms);
    ++predictions_;
    RETURN_IF_ERROR(FlyWhileComputing(ms, o_.predict_latency_s));
    if (!response.ok()) {
      const absl::StatusCode code = response.status().code();
      if (code == absl::StatusCode::kUnimplemented) {
        spm_state_ = SpmState::kOff;
        Log(absl::StrCat("SurfacePrediction answered UNIMPLEMENTED (", response.status().message(),
                         "): no surface prediction this mission; the planner explores instead (exploration mode)"));
      } else if (code == absl::StatusCode::kUnavailable) {
        if (spm_state_ != SpmState::kRetry) {
          Log(absl::StrCat("SurfacePrediction is UNAVAILABLE (", response.status().message(), "): ",
                           have_prediction_ ? "keeping the last prediction" : "exploring", " and retrying every ",
                           o_.predict_period_s, " s"));
        }
        spm_state_ = SpmState::kRetry;
      } else {
        ++spm_errors_;
        if (spm_errors_ <= 3) {
          Log(absl::StrCat("SurfacePrediction failed (", response.status().ToString(), "); ",
                           have_prediction_ ? "keeping the last prediction" : "exploring meanwhile"));
        }
      }
      return absl::OkStatus();
    }
    if (response->timings().inference_ms() > 0) stats_.Add("spm_inference", response->timings().inference_ms());
    auto cloud = FromProto(response->predicted_surface(), "predicted_surface");
    if (!cloud.ok() || cloud->empty()) {
      ++spm_errors_;
      Log(absl::StrCat("SurfacePrediction returned ", cloud.ok() ? "an empty prediction" : cloud.status().ToString(),
                       "; ignored"));
      return absl::OkStatus();
    }
    if (spm_state_ != SpmState::kActive) {
      Log(absl::StrCat("surface prediction from model ", response->model_id(), " ", response->model_version(), ": ",
                       cloud->size(), " points; planning in coverage mode"));
    }
    spm_state_ = SpmState::kActive;
    last_predict_request_ = std::move(request);
    last_prediction_ = std::move(*response);
    return Accept(std::move(*cloud));
  }

  // A new M_P (last_prediction_ and last_predict_request_ already set): a
  // replan when it changed against the one the current plan used, and its PLY.
  absl::Status Accept(PointCloud3f cloud) {
    const double changed = have_prediction_
                               ? std::max(UnmatchedShare(cloud, plan_prediction_cells_),
                                          UnmatchedShare(prediction_cloud_, Cells(cloud)))
                               : 1.0;
    if (changed > o_.prediction_change_share) prediction_changed_ = true;
    prediction_cloud_ = std::move(cloud);
    have_prediction_ = true;
    if (o_.prediction_every > 0 && (predictions_written_++ % o_.prediction_every) == 0) {
      const std::string path = absl::StrFormat("%s/predictions/prediction_%04d_cycle_%04d.ply", o_.out_dir,
                                               predictions_ - 1, cycles_);
      RETURN_IF_ERROR(WritePly(path, prediction_cloud_));
    }
    return absl::OkStatus();
  }

  // kObservedMap and kOrbitMap: the map's own surface is M_P, no service call.
  absl::Status UseMapAsPrior(PointCloud3f surface) {
    ++predictions_;
    const bool first = !have_prediction_;
    if (o_.prior == PriorSource::kOrbitMap) {
      spm_state_ = SpmState::kOff;  // the coarse model of the orbit, kept from now on
      Log(absl::StrCat("coarse model from the predefined orbit: ", surface.size(),
                       " map surface points; planning the coverage of it from now on"));
    } else if (first) {
      Log(absl::StrCat("no surface prediction: the map's own surface (", surface.size(),
                       " points, refreshed every ", o_.predict_period_s, " s) is what the planner covers"));
    }
    last_prediction_.Clear();
    last_prediction_.set_model_id(o_.prior == PriorSource::kOrbitMap ? "orbit-map" : "observed-map");
    *last_prediction_.mutable_predicted_surface() = ToProto(surface);
    last_predict_request_.Clear();
    return Accept(std::move(surface));
  }

  // The drone flies on (its last trajectory, or hovering) while the client computes.
  absl::Status FlyWhileComputing(double compute_ms, double model_latency_s) {
    const double s = o_.compute_time_scale > 0 ? o_.compute_time_scale * compute_ms / 1000.0 : model_latency_s;
    compute_in_flight_s_ += s;
    return Advance(s);
  }

  // --- Planning ---------------------------------------------------------------

  absl::Status Cycle() {
    resume_pending_ = false;
    const int cycle = cycles_++;
    const double request_time = now();
    const Pose4 pose = uav_->pose();
    v1::PlanRequest request;
    request.set_drone_id(o_.drone_id);
    request.set_request_id(absl::StrCat("cycle-", cycle));
    const auto t0 = Clock::now();
    auto snapshot = EncodeSnapshot(map_->ToSnapshotContent());
    if (!snapshot.ok()) return snapshot.status();
    const double encode_ms = MsSince(t0);
    stats_.Add("snapshot_encode", encode_ms);
    last_snapshot_bytes_ = static_cast<int64_t>(snapshot->ByteSizeLong());
    *request.mutable_map() = std::move(*snapshot);
    const bool coverage_mode = have_prediction_;
    if (coverage_mode) *request.mutable_predicted_surface() = last_prediction_.predicted_surface();
    *request.mutable_pose() = ToProto(pose);
    ToProto(uav_->state().velocity_mps, request.mutable_velocity_mps());
    ToProto(acceleration_, request.mutable_acceleration_mps2());
    *request.mutable_last_global_direction() = last_global_direction_;
    *request.mutable_config() = config_;
    *request.mutable_params() = o_.planner_params;
    request.set_mode(coverage_mode ? v1::PLAN_MODE_COVERAGE : v1::PLAN_MODE_EXPLORATION);
    request.set_time_s(request_time);
    *request.mutable_state() = mission_state_;  // as the last response returned it
    ++(coverage_mode ? coverage_cycles_ : exploration_cycles_);

    const auto t1 = Clock::now();
    absl::StatusOr<v1::PlanResponse> response = services_->Plan(request, absl::Milliseconds(1000.0 * o_.plan_timeout_s));
    const double plan_ms = MsSince(t1);
    stats_.Add("plan_rpc", plan_ms);
    RETURN_IF_ERROR(FlyWhileComputing(encode_ms + plan_ms, o_.plan_latency_s));
    last_cycle_s_ = now();

    if (o_.log_cycles) {
      if (response.ok()) {
        const v1::Trajectory& tr = response->trajectory();
        std::string goal = "none";
        if (response->local_path_size() > 0) {
          const v1::Pose& g = response->local_path(response->local_path_size() - 1).pose();
          goal = absl::StrFormat("(%.2f, %.2f, %.2f, yaw %.2f)", g.position_m().x(), g.position_m().y(),
                                 g.position_m().z(), g.yaw_rad());
        }
        Log(absl::StrFormat("cycle %d at t %.1f s from (%.2f, %.2f, %.2f, yaw %.2f): %s in %.0f ms, trajectory %.1f s "
                            "(%d samples) to %s via %d local waypoints, uncovered %u predicted + %u observed: %s",
                            cycle, request_time, pose.position_m.x(), pose.position_m.y(), pose.position_m.z(),
                            pose.yaw_rad, PlanStatusName(response->status()), plan_ms, tr.duration_s(),
                            tr.sample_yaws_rad_size(), goal, response->local_path_size(),
                            response->uncovered().predicted_points(), response->uncovered().observed_points(),
                            response->message()));
      } else {
        Log(absl::StrFormat("cycle %d at t %.1f s: %s in %.0f ms", cycle, request_time, response.status().ToString(),
                            plan_ms));
      }
    }
    absl::Status fatal;
    if (!response.ok()) {
      const absl::StatusCode code = response.status().code();
      // No planner behind the address, or not allowed to use it: replanning cannot help. Anything else
      // (deadline, unavailable, a planner's internal error, even INVALID_ARGUMENT about its own
      // intermediate results) is one failed cycle; max_failed_cycles in a row end the mission.
      if (code == absl::StatusCode::kUnimplemented || code == absl::StatusCode::kPermissionDenied ||
          code == absl::StatusCode::kUnauthenticated) {
        fatal = absl::Status(code, absl::StrCat("cycle ", cycle, ": ", response.status().message()));
      } else if (code == absl::StatusCode::kUnavailable || code == absl::StatusCode::kDeadlineExceeded ||
                 code == absl::StatusCode::kResourceExhausted || code == absl::StatusCode::kCancelled) {
        // (The client never cancels its calls: CANCELLED is a server going down.)
        RETURN_IF_ERROR(PlannerOutage(cycle, response.status()));
      } else {
        Failed(cycle, absl::StrCat("call failed: ", response.status().ToString()));
      }
    } else {
      const v1::PlannerTimings& t = response->timings();
      stats_.Add("planner_decode", t.decode_ms());
      stats_.Add("planner_uncovered", t.uncovered_ms());
      stats_.Add("planner_internal_space", t.ghpr_ms());
      stats_.Add("planner_clustering", t.clustering_ms());
      stats_.Add("planner_viewpoints", t.viewpoints_ms());
      stats_.Add("planner_cost_matrix", t.cost_matrix_ms());
      stats_.Add("planner_atsp", t.atsp_ms());
      stats_.Add("planner_local", t.local_ms());
      stats_.Add("planner_trajectory", t.trajectory_ms());
      stats_.Add("planner_total", t.total_ms());
      ++map_cache_[MapCacheName(t.map_cache())];
      if (outage_start_) {
        const double lasted_s = MsSince(*outage_start_) / 1000.0;
        outage_total_s_ += lasted_s;
        Log(absl::StrFormat("cycle %d: the planner answers again after %.1f s of wall time and %d retries", cycle,
                            lasted_s, outage_retries_));
        outage_start_.reset();
      }
      last_message_ = response->message();
      mission_state_ = response->state();
      // Progress: less left to cover, or more of the map covered (in
      // exploration the uncovered count grows with the map at first).
      const double uncovered = response->uncovered().total_points();
      const double covered = response->uncovered().covered_surface_voxels();
      if (best_uncovered_ < 0 || uncovered < 0.98 * best_uncovered_ || covered > 1.005 * best_covered_ + 10) {
        last_progress_s_ = now();
      }
      best_uncovered_ = best_uncovered_ < 0 ? uncovered : std::min(best_uncovered_, uncovered);
      best_covered_ = std::max(best_covered_, covered);
      if (response->complete() || response->status() == v1::PLAN_STATUS_COMPLETE) {
        complete_ = true;
        stop_reason_ = absl::StrCat("the planner reports complete (", response->message(), ")");
        Log(absl::StrCat("cycle ", cycle, ": ", stop_reason_));
      } else if ((response->status() == v1::PLAN_STATUS_OK || response->status() == v1::PLAN_STATUS_APPROXIMATE) &&
                 HasTrajectory(response->trajectory())) {
        auto trajectory = TrajectoryReference::Create(response->trajectory());
        if (!trajectory.ok()) {
          Failed(cycle, absl::StrCat("unusable trajectory: ", trajectory.status().message()));
        } else {
          Follow(std::move(*trajectory));
          if (failed_in_row_ > 0) {
            Log(absl::StrCat("cycle ", cycle, ": a trajectory again after ", failed_in_row_, " failed cycle(s)"));
          }
          failed_in_row_ = 0;
          last_global_direction_ = response->global_direction();
          if (have_prediction_) plan_prediction_cells_ = Cells(prediction_cloud_);
          prediction_changed_ = false;
          if (response->approximate()) ++approximate_cycles_;
        }
      } else {
        if (response->status() == v1::PLAN_STATUS_NO_PATH) ++no_path_cycles_;
        Failed(cycle, absl::StrCat(PlanStatusName(response->status()), ": ", response->message()));
      }
    }
    if (recorder_) {
      v1::RecordedPlanningCycle record;
      record.set_cycle(cycle);
      record.set_time_s(request_time);
      *record.mutable_true_pose() = ToProto(pose);
      if (coverage_mode) {
        *record.mutable_predict_request() = last_predict_request_;
        *record.mutable_predict_response() = last_prediction_;
      }
      *record.mutable_plan_request() = std::move(request);
      if (response.ok()) *record.mutable_plan_response() = *response;
      record.set_plan_latency_ms(plan_ms);
      RETURN_IF_ERROR(recorder_->Append(record));
    }
    return fatal;
  }

  void Hover(double seconds) {
    const Pose4 here = uav_->pose();
    ref_ = [here](double) {
      sim::ReferencePoint r;
      r.position_m = here.position_m;
      r.yaw_rad = here.yaw_rad;
      return r;
    };
    ref_kind_ = RefKind::kHover;
    hover_until_s_ = now() + seconds;
    ref_goal_ = here.position_m;
  }

  // The planner could not be reached: hold the position and retry after a
  // wait on the wall clock that doubles with every retry (or the server's
  // "retry after N ms" hint, when longer). The drone hovers for as long in
  // mission time.
  absl::Status PlannerOutage(int cycle, const absl::Status& status) {
    if (!outage_start_) {
      outage_start_ = Clock::now();
      outage_retries_ = 0;
      ++outages_;
      Log(absl::StrFormat("cycle %d: the planner cannot be reached (%s): holding position, retrying with backoff for "
                          "up to %.0f s",
                          cycle, status.ToString(), o_.planner_outage_s));
    }
    outage_error_ = status.ToString();
    double wait_s = std::min(o_.planner_retry_max_s, o_.planner_retry_initial_s * std::pow(2.0, outage_retries_));
    const std::string message(status.message());
    if (const std::size_t at = message.find("retry after "); at != std::string::npos) {
      wait_s = std::max(wait_s, std::atof(message.c_str() + at + 12) / 1000.0);
    }
    ++outage_retries_;
    Hover(wait_s);
    std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(wait_s * 1e6)));
    return absl::OkStatus();
  }

  // No trajectory this cycle: hover where the drone is and replan soon.
  void Failed(int cycle, const std::string& why) {
    ++failed_cycles_;
    ++failed_in_row_;
    last_failure_ = why;
    if (failed_in_row_ == 1 || failed_in_row_ % 5 == 0) {
      Log(absl::StrFormat("cycle %d: no trajectory (%s); hovering %.1f s and replanning%s", cycle, why,
                          o_.hover_before_replan_s,
                          failed_in_row_ > 1 ? absl::StrCat(" [", failed_in_row_, " in a row]") : ""));
    }
    Hover(o_.hover_before_replan_s);
  }

  // --- Outputs ----------------------------------------------------------------

  absl::Status Finish() {
    absl::Status first;
    auto keep = [&first](absl::Status s) {
      if (first.ok() && !s.ok()) first = std::move(s);
    };
    trajectory_csv_.close();
    collisions_csv_.close();
    keep(dataset_->Finish());
    if (recorder_) keep(recorder_->Close());
    keep(WritePly(o_.out_dir + "/map.ply", map_->SurfacePoints(true)));
    keep(WriteTimeline());
    const double wall_s = MsSince(wall_start_) / 1000.0;
    result_.completed = complete_;
    result_.stop_reason = stop_reason_;
    result_.mode = coverage_cycles_ > 0 && exploration_cycles_ > 0 ? "coverage+exploration"
                   : coverage_cycles_ > 0                          ? "coverage"
                                                                   : "exploration";
    result_.flight_time_s = now();
    result_.path_length_m = path_length_;
    result_.images = static_cast<int64_t>(dataset_->images().size());
    result_.planning_cycles = cycles_;
    result_.failed_cycles = failed_cycles_;
    result_.planner_outages = outages_;
    result_.planner_outage_s = outage_total_s_ + (outage_start_ ? MsSince(*outage_start_) / 1000.0 : 0.0);
    result_.collisions = static_cast<int64_t>(collisions_.size());
    result_.resumes = resumes_;
    result_.safety_stops = safety_stops_;
    result_.coverage = coverage_->coverage();
    result_.out_dir = o_.out_dir;
    result_.report_path = o_.out_dir + "/report.json";
    if (o_.write_pictures) {
      const auto t0 = Clock::now();
      const std::string caption = absl::StrFormat("%s, path %.1f m, %d images, coverage %.1f %%", scene_.name,
                                                  path_length_, static_cast<int>(result_.images),
                                                  100.0 * coverage_->coverage());
      keep(WritePathPictures(*renderer_, scene_, path_points_, capture_points_, caption, o_.out_dir + "/pictures",
                             o_.pictures));
      keep(WriteCoveragePictures(*renderer_, scene_, *coverage_, caption, o_.out_dir + "/pictures", o_.pictures));
      pictures_ms_ = MsSince(t0);
    }
    result_.wall_time_s = MsSince(wall_start_) / 1000.0;
    keep(WriteReport(wall_s));
    Log(absl::StrFormat(
        "%s: %s. path %.1f m, flight %.1f s, %d images, coverage %.1f %%, %d planning cycles (%d without a "
        "trajectory), %d collisions, wall %.1f s",
        complete_ ? "complete" : "stopped", stop_reason_, path_length_, now(), static_cast<int>(result_.images),
        100.0 * coverage_->coverage(), cycles_, static_cast<int>(failed_cycles_), static_cast<int>(collisions_.size()),
        result_.wall_time_s));
    Log(absl::StrCat("outputs in ", o_.out_dir, " (report.json, images/, colmap/, pictures/)"));
    return first;
  }

  // coverage_timeline.csv: coverage, path and images against mission time,
  // every timeline_period_s and at the end.
  absl::Status WriteTimeline() {
    timeline_.push_back({now(), path_length_, coverage_->coverage(), static_cast<int64_t>(dataset_->images().size())});
    std::ofstream out(o_.out_dir + "/coverage_timeline.csv");
    out << "time_s,path_length_m,coverage,images\n";
    for (const TimelineRow& r : timeline_) {
      out << absl::StrFormat("%.2f,%.3f,%.5f,%d\n", r.time_s, r.path_m, r.coverage, r.images);
    }
    if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", o_.out_dir, "/coverage_timeline.csv"));
    return absl::OkStatus();
  }

  std::string MethodName() const {
    if (!o_.method.empty()) return o_.method;
    if (o_.plan) return "offline_plan";
    return absl::StrCat(PriorSourceName(o_.prior), o_.orbit_first ? "+orbit" : "");
  }

  // What the planner gave up on (MissionState.given_up), by reason.
  void WriteGivenUp(JsonWriter* j) const {
    int64_t counts[5] = {0, 0, 0, 0, 0}, points = 0;
    for (const v1::GivenUpRegion& r : mission_state_.given_up()) {
      ++counts[std::clamp(static_cast<int>(r.reason()), 0, 4)];
      points += r.points();
    }
    j->BeginObject("given_up");
    j->Add("regions", static_cast<int64_t>(mission_state_.given_up_size())).Add("points", points);
    j->Add("unviewable", counts[v1::GIVE_UP_REASON_UNVIEWABLE]).Add("no_viewpoint", counts[v1::GIVE_UP_REASON_NO_VIEWPOINT]);
    j->Add("unreachable", counts[v1::GIVE_UP_REASON_UNREACHABLE]).Add("no_progress", counts[v1::GIVE_UP_REASON_NO_PROGRESS]);
    j->BeginArray("list");
    for (const v1::GivenUpRegion& r : mission_state_.given_up()) {
      j->BeginObject();
      j->Add("reason", v1::GiveUpReason_Name(r.reason())).Add("points", static_cast<int64_t>(r.points()));
      j->Add("x_m", r.centroid_m().x()).Add("y_m", r.centroid_m().y()).Add("z_m", r.centroid_m().z());
      j->Add("radius_m", r.radius_m()).Add("time_s", r.time_s());
      j->EndObject();
    }
    j->EndArray();
    j->EndObject();
  }

  absl::Status WriteReport(double wall_s) {
    JsonWriter j;
    j.BeginObject();
    j.Add("scene", scene_.name).Add("drone_id", o_.drone_id);
    j.Add("method", MethodName()).Add("prior", PriorSourceName(o_.prior)).Add("orbit_first", o_.orbit_first);
    j.Add("start_azimuth_deg", o_.start_azimuth_rad * 180 / M_PI);
    j.Add("planner", services_->planner_endpoint()).Add("spm", services_->spm_endpoint());
    j.Add("spm_model", have_prediction_ ? absl::StrCat(last_prediction_.model_id(), " ", last_prediction_.model_version())
                                        : std::string("none"));
    j.Add("mode", result_.mode);
    j.Add("completed", complete_).Add("stop_reason", stop_reason_).Add("last_planner_message", last_message_);
    j.Add("path_length_m", path_length_).Add("flight_time_s", now());
    j.Add("images", result_.images).Add("planning_cycles", cycles_);
    j.Add("coverage_cycles", coverage_cycles_).Add("exploration_cycles", exploration_cycles_);
    j.Add("failed_cycles", failed_cycles_).Add("no_path_cycles", no_path_cycles_);
    j.Add("planner_outages", result_.planner_outages).Add("planner_outage_s", result_.planner_outage_s);
    j.Add("approximate_cycles", approximate_cycles_).Add("safety_stops", safety_stops_);
    WriteGivenUp(&j);
    j.Add("predictions", static_cast<int64_t>(predictions_)).Add("spm_errors", spm_errors_);
    j.BeginObject("replan_triggers");
    for (const auto& [name, count] : triggers_) j.Add(name, count);
    j.EndObject();
    // How the planner's per-drone cache served the plans (PlannerTimings.map_cache):
    // behind a load balancer, what drone affinity buys.
    j.BeginObject("planner_map_cache");
    for (const auto& [name, count] : map_cache_) j.Add(name, count);
    j.EndObject();
    j.Add("coverage", coverage_->coverage());
    // The same over the surface a capture view can see at <= 60 deg off its
    // normal (the planner's bound, core/camera.h: LowestViewableNormalZ): without
    // the undersides of eaves and canopies, which face the ground.
    const double min_nz = LowestViewableNormalZ(capture_pitch_, config_.capture_camera().vfov_rad(), kMaxViewIncidence_rad);
    int64_t viewable = 0, viewable_covered = 0;
    const PointCloud3f& samples = coverage_->samples();
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (samples.has_normals() && samples.normals[i].z() < min_nz) continue;
      ++viewable;
      viewable_covered += coverage_->covered()[i] ? 1 : 0;
    }
    j.Add("coverage_viewable", viewable > 0 ? static_cast<double>(viewable_covered) / viewable : 0.0);
    j.BeginObject("coverage_details");
    j.Add("viewable_samples", viewable).Add("viewable_min_normal_z", min_nz);
    const CoverageOptions& co = coverage_->options();
    j.Add("definition",
          "share of ground-truth exterior surface samples seen by >= min_views captured images (in the frustum, "
          "within range, facing the camera within max_incidence_deg, unoccluded by ray cast) with two of them at "
          ">= min_triangulation_angle_deg");
    j.Add("samples", coverage_->total()).Add("covered", coverage_->covered_count());
    j.Add("seen_by_one_image", coverage_->seen_count()).Add("seen_share", coverage_->seen_share());
    j.Add("points_per_m2", co.points_per_m2).Add("min_views", co.min_views);
    j.Add("min_triangulation_angle_deg", co.min_triangulation_angle_rad * 180 / M_PI);
    j.Add("max_incidence_deg", co.max_incidence_angle_rad * 180 / M_PI);
    j.Add("min_range_m", co.min_range_m).Add("max_range_m", co.max_range_m);
    j.EndObject();
    j.Add("resumes", resumes_);
    j.Add("collisions", static_cast<int64_t>(collisions_.size()));
    j.BeginArray("collision_list");
    for (std::size_t i = 0; i < collisions_.size() && i < 20; ++i) {
      const sim::Collision& c = collisions_[i];
      j.BeginObject().Add("time_s", c.time_s).Add("x_m", c.position_m.x()).Add("y_m", c.position_m.y());
      j.Add("z_m", c.position_m.z()).Add("with", c.is_ground ? "ground" : "building").EndObject();
    }
    j.EndArray();
    j.BeginObject("compute_ms");
    for (const std::string& stage : stats_.stages()) {
      const LatencyStats::Summary s = stats_.Summarize(stage);
      j.BeginObject(stage).Add("count", s.count).Add("p50", s.p50_ms).Add("p95", s.p95_ms);
      j.Add("mean", s.mean_ms).Add("max", s.max_ms).Add("total", s.total_ms).EndObject();
    }
    j.EndObject();
    j.Add("compute_time_in_flight_s", compute_in_flight_s_);
    j.Add("compute_time_scale", o_.compute_time_scale);
    j.Add("compute_latency_model", o_.compute_time_scale > 0 ? "measured" : "fixed");
    j.Add("plan_latency_s", o_.plan_latency_s).Add("predict_latency_s", o_.predict_latency_s);
    j.Add("wall_time_s", wall_s).Add("pictures_ms", pictures_ms_);
    j.Add("sim_seconds_per_wall_second", wall_s > 0 ? now() / wall_s : 0.0);
    j.BeginObject("machine");
    j.Add("hardware_threads", static_cast<int64_t>(std::thread::hardware_concurrency()));
    j.Add("loadavg_start", load_start_).Add("loadavg_end", LoadAverage());
    j.EndObject();
    j.BeginObject("map");
    j.Add("resolution_m", map_->resolution()).Add("occupied_voxels", map_->occupied_count());
    j.Add("allocated_blocks", map_->allocated_blocks()).Add("depth_frames", depth_frames_);
    j.Add("last_snapshot_bytes", last_snapshot_bytes_);
    j.EndObject();
    j.BeginObject("capture");
    j.Add("width_px", o_.capture.width_px).Add("height_px", o_.capture.height_px);
    j.Add("period_s", o_.capture.period_s).Add("distance_m", o_.capture.distance_m);
    j.Add("angle_deg", o_.capture.angle_rad * 180 / M_PI).Add("images_written", o_.capture.write_images);
    j.Add("fx", capture_camera_.fx).Add("fy", capture_camera_.fy).Add("cx", capture_camera_.cx).Add("cy", capture_camera_.cy);
    j.EndObject();
    j.BeginObject("files");
    j.Add("images", "images/").Add("manifest", "manifest.csv").Add("colmap", "colmap/");
    j.Add("trajectory", "trajectory.csv").Add("map", "map.ply").Add("coverage_timeline", "coverage_timeline.csv");
    j.Add("predictions", o_.prediction_every > 0 && have_prediction_ ? "predictions/" : "");
    j.Add("record", o_.record ? "mission.prmission" : "");
    j.Add("pictures", o_.write_pictures ? "pictures/" : "");
    j.EndObject();
    j.EndObject();
    std::ofstream out(result_.report_path);
    out << j.str();
    if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", result_.report_path));
    return absl::OkStatus();
  }

  // Inputs.
  const sim::Scene& scene_;
  MissionOptions o_;
  MissionServices* services_;
  v1::MissionConfig config_;
  PinholeCamera depth_camera_, capture_camera_;
  double depth_pitch_ = 0.0, capture_pitch_ = 0.0;

  // The world and the drone.
  std::unique_ptr<sim::Renderer> renderer_;
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<DepthIntegrator> integrator_;
  std::unique_ptr<sim::Uav> uav_;
  Eigen::Vector3d last_position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_ = Eigen::Vector3d::Zero();
  double path_length_ = 0.0;
  int reported_collisions_ = 0;
  int64_t depth_frames_ = 0;

  // What the drone follows.
  sim::Reference ref_;
  RefKind ref_kind_ = RefKind::kTakeoff;
  double ref_end_s_ = 0.0;
  Eigen::Vector3d ref_goal_ = Eigen::Vector3d::Zero();
  double hover_until_s_ = 0.0;

  // Schedules (mission time).
  double next_depth_s_ = 0.0, next_row_s_ = 0.0, next_progress_s_ = 0.0, next_predict_s_ = 0.0;
  double next_timeline_s_ = 0.0;
  struct TimelineRow {
    double time_s, path_m, coverage;
    int64_t images;
  };
  std::vector<TimelineRow> timeline_;
  double last_cycle_s_ = 0.0;

  // Prediction.
  SpmState spm_state_ = SpmState::kUnknown;
  bool have_prediction_ = false;
  bool prediction_changed_ = false;
  PointCloud3f prediction_cloud_;
  absl::flat_hash_set<int64_t> plan_prediction_cells_;
  v1::PredictRequest last_predict_request_;
  v1::PredictResponse last_prediction_;
  int predictions_ = 0, predictions_written_ = 0;
  int64_t spm_errors_ = 0;

  // Planning.
  int cycles_ = 0;
  // The planner's mission state (planner.proto MissionState): what the last
  // response returned, sent back unchanged with the next request.
  v1::MissionState mission_state_;
  double best_uncovered_ = -1.0, best_covered_ = 0.0, last_progress_s_ = 0.0;
  int64_t safety_stops_ = 0;
  int64_t failed_cycles_ = 0, failed_in_row_ = 0, no_path_cycles_ = 0, approximate_cycles_ = 0;
  // Planner outages (MissionOptions::planner_outage_s): when the current one
  // began (wall clock), its retries, and the totals.
  std::optional<Clock::time_point> outage_start_;
  int outage_retries_ = 0;
  int64_t outages_ = 0;
  double outage_total_s_ = 0.0;
  std::string outage_error_;
  int64_t coverage_cycles_ = 0, exploration_cycles_ = 0;
  std::string last_failure_, last_message_;
  v1::Vec3 last_global_direction_;
  std::map<std::string, int64_t> triggers_;
  std::map<std::string, int64_t> map_cache_;  // plans by PlannerTimings.map_cache
  bool complete_ = false;
  bool stop_ = false;  // the mission ends without completing (an offline plan's safety stop)
  std::string stop_reason_;
  double planned_length_m_ = 0.0;
  int64_t last_snapshot_bytes_ = 0;
  double compute_in_flight_s_ = 0.0;

  // Capture and outputs.
  CapturePolicy capture_policy_;
  std::unique_ptr<CoverageEvaluator> coverage_;
  std::unique_ptr<DatasetWriter> dataset_;
  std::unique_ptr<RecordedMissionWriter> recorder_;
  std::ofstream trajectory_csv_, collisions_csv_;
  std::vector<sim::Collision> collisions_;  // this mission's, before a resume too (collisions.csv)
  int64_t resumes_ = 0;                     // times this mission was resumed (MissionOptions::resume)
  bool resume_pending_ = false;             // resumed: the first plan is due
  std::vector<Eigen::Vector3d> path_points_, capture_points_;
  LatencyStats stats_;
  Clock::time_point wall_start_;
  std::string load_start_;
  double pictures_ms_ = 0.0;
  MissionResult result_;
};

}  // namespace

const char* PriorSourceName(PriorSource source) {
  switch (source) {
    case PriorSource::kPredicted: return "predicted";
    case PriorSource::kObservedMap: return "observed_map";
    case PriorSource::kOrbitMap: return "orbit_map";
  }
  return "unknown";
}

absl::Status MissionOptions::Validate() const {
  if (resume && plan) return absl::InvalidArgumentError("resume: an offline plan is flown again from its start, not resumed");
  if (plan && (!start_pose || orbit_first)) {
    return absl::InvalidArgumentError("plan: needs start_pose (the plan's start) and no orbit_first");
  }
  if (prior == PriorSource::kOrbitMap && !orbit_first) {
    return absl::InvalidArgumentError("prior: orbit_map needs orbit_first (the coarse model comes from the orbit)");
  }
  if (!(orbit.standoff_m > 0 && orbit.height_share > 0 && orbit.speed_share > 0 && orbit.speed_share <= 1)) {
    return absl::InvalidArgumentError("orbit: standoff_m and height_share must be > 0, speed_share in (0, 1]");
  }
  if (!std::isfinite(start_azimuth_rad)) return absl::InvalidArgumentError("start_azimuth_rad: must be finite");
  if (!(timeline_period_s > 0)) return absl::InvalidArgumentError("timeline_period_s: must be > 0");
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (drone_id.empty() || drone_id.size() > 128) return absl::InvalidArgumentError("drone_id: 1-128 characters");
  if (out_dir.empty()) return absl::InvalidArgumentError("out_dir: must not be empty");
  if (!positive(max_flight_time_s)) return absl::InvalidArgumentError("max_flight_time_s: must be > 0");
  if (!non_negative(max_path_length_m) || !non_negative(max_wall_time_s) || max_cycles < 0 || max_failed_cycles < 0) {
    return absl::InvalidArgumentError("max_path_length_m, max_wall_time_s, max_cycles, max_failed_cycles: must be >= 0");
  }
  if (!positive(planner_outage_s)) return absl::InvalidArgumentError("planner_outage_s: must be > 0");
  if (!positive(planner_retry_initial_s) || !(planner_retry_max_s >= planner_retry_initial_s) ||
      !std::isfinite(planner_retry_max_s)) {
    return absl::InvalidArgumentError("planner_retry_initial_s, planner_retry_max_s: must be > 0, the max >= the initial");
  }
  if (!positive(replan_period_s)) return absl::InvalidArgumentError("replan_period_s: must be > 0");
  if (!positive(goal_reached_m)) return absl::InvalidArgumentError("goal_reached_m: must be > 0");
  if (!positive(hover_before_replan_s)) return absl::InvalidArgumentError("hover_before_replan_s: must be > 0");
  if (!positive(plan_timeout_s) || !positive(predict_timeout_s)) {
    return absl::InvalidArgumentError("plan_timeout_s, predict_timeout_s: must be > 0");
  }
  if (!positive(predict_period_s)) return absl::InvalidArgumentError("predict_period_s: must be > 0");
  if (!(prediction_change_share >= 0 && prediction_change_share <= 1)) {
    return absl::InvalidArgumentError("prediction_change_share: must be in [0, 1]");
  }
  if (spm_input_points < 1 || spm_input_points > (1 << 20)) {
    return absl::InvalidArgumentError("spm_input_points: must be in [1, 1048576]");
  }
  if (!non_negative(compute_time_scale)) return absl::InvalidArgumentError("compute_time_scale: must be >= 0");
  if (!non_negative(safety.horizon_s) || !positive(safety.step_s) || !positive(safety.clearance_m)) {
    return absl::InvalidArgumentError("safety: horizon_s must be >= 0, step_s and clearance_m > 0");
  }
  if (!non_negative(plan_latency_s) || !non_negative(predict_latency_s)) {
    return absl::InvalidArgumentError("plan_latency_s, predict_latency_s: must be >= 0");
  }
  if (!(sim_step_s > 0 && sim_step_s <= 0.2)) return absl::InvalidArgumentError("sim_step_s: must be in (0, 0.2]");
  if (!(depth_period_s >= sim_step_s) || !std::isfinite(depth_period_s)) {
    return absl::InvalidArgumentError("depth_period_s: must be finite and >= sim_step_s");
  }
  if (depth_pixel_stride < 1 || depth_pixel_stride > 16) {
    return absl::InvalidArgumentError("depth_pixel_stride: must be in [1, 16]");
  }
  if (!non_negative(max_stall_s)) return absl::InvalidArgumentError("max_stall_s: must be >= 0");
  if (!non_negative(map_margin_m)) return absl::InvalidArgumentError("map_margin_m: must be >= 0");
  if (!(map_resolution_m >= 0.02 && map_resolution_m <= 1.0)) {
    return absl::InvalidArgumentError("map_resolution_m: must be in [0.02, 1]");
  }
  if (!non_negative(start_standoff_m) || !non_negative(takeoff_height_m)) {
    return absl::InvalidArgumentError("start_standoff_m, takeoff_height_m: must be >= 0");
  }
  if (!(initial_look_rad >= 0 && initial_look_rad <= 2 * M_PI)) {
    return absl::InvalidArgumentError("initial_look_rad: must be in [0, 2 pi]");
  }
  if (start_pose && (!start_pose->position_m.allFinite() || !std::isfinite(start_pose->yaw_rad))) {
    return absl::InvalidArgumentError("start_pose: must be finite");
  }
  if (absl::Status s = capture.Validate(); !s.ok()) return s;
  if (absl::Status s = coverage.Validate(); !s.ok()) return s;
  if (write_pictures && (pictures.width_px < 64 || pictures.height_px < 64 || pictures.width_px > 8192 ||
                         pictures.height_px > 8192 || !(pictures.hfov_rad > 0 && pictures.hfov_rad < M_PI))) {
    return absl::InvalidArgumentError("pictures: width and height in [64, 8192], hfov in (0, pi)");
  }
  if (prediction_every < 0) return absl::InvalidArgumentError("prediction_every: must be >= 0");
  if (!positive(trajectory_period_s)) return absl::InvalidArgumentError("trajectory_period_s: must be > 0");
  if (!non_negative(progress_period_s)) return absl::InvalidArgumentError("progress_period_s: must be >= 0");
  if (!config.has_target_bounds() || !config.has_flight_bounds()) {
    return absl::InvalidArgumentError("config: needs target_bounds and flight_bounds (see MissionConfigForScene)");
  }
  return absl::OkStatus();
}

Bounds3d MissionMapBounds(const v1::MissionConfig& config, double margin_m) {
  const Bounds3d flight = FromProto(config.flight_bounds());
  return Bounds3d(flight.min() - Eigen::Vector3d(margin_m, margin_m, 0.0),
                  flight.max() + Eigen::Vector3d::Constant(margin_m));
}

Pose4 MissionStartPose(const v1::MissionConfig& config, double azimuth_rad, double standoff_m) {
  const Bounds3d target = FromProto(config.target_bounds());
  // Along the azimuth, standoff_m beyond where the ray leaves the footprint.
  const Eigen::Vector2d u(std::cos(azimuth_rad), std::sin(azimuth_rad));
  const Eigen::Vector2d half = 0.5 * target.sizes().head<2>();
  const double exit = std::min(std::abs(u.x()) > 1e-9 ? half.x() / std::abs(u.x()) : 1e18,
                               std::abs(u.y()) > 1e-9 ? half.y() / std::abs(u.y()) : 1e18);
  const Eigen::Vector2d xy = target.center().head<2>() + u * (exit + standoff_m);
  Pose4 start;
  start.position_m = {xy.x(), xy.y(), config.ground_height_m() + 0.3};
  const Eigen::Vector3d to = target.center() - start.position_m;
  start.yaw_rad = std::atan2(to.y(), to.x());
  return start;
}

v1::MissionConfig MissionConfigForScene(const sim::Scene& scene, v1::MissionConfig base, double margin_xy_m,
                                        double margin_z_m) {
  const Bounds3d& b = scene.target_bounds;
  *base.mutable_target_bounds() = ToProto(b);
  const Eigen::Vector3d lo(b.min().x() - margin_xy_m, b.min().y() - margin_xy_m, base.ground_height_m());
  const Eigen::Vector3d hi(b.max().x() + margin_xy_m, b.max().y() + margin_xy_m, b.max().z() + margin_z_m);
  *base.mutable_flight_bounds() = ToProto(Bounds3d(lo, hi));
  return base;
}

absl::StatusOr<MissionResult> RunMission(const sim::Scene& scene, const MissionOptions& options,
                                         MissionServices* services) {
  if (services == nullptr) return absl::InvalidArgumentError("RunMission: no services");
  Mission mission(scene, options, services);
  return mission.Run();
}

}  // namespace predrecon::client
