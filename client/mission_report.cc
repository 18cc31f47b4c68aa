// The mission's outputs: trajectory.csv and collisions.csv as it flies;
// report.json, coverage_timeline.csv, map.ply, the pictures and the result
// at the end.
#include "client/internal/mission_loop.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <tuple>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/path_shape.h"
#include "client/services.h"
#include "core/file_io.h"
#include "core/proto_convert.h"
#include "core/point_cloud_io.h"
#include "core/status_macros.h"

namespace predrecon::client::internal {

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  if (!(in >> a >> b >> c)) return "unknown";
  return absl::StrCat(a, " ", b, " ", c);
}


// trajectory.csv and collisions.csv, written from `trajectory` and
// `collisions` (whole files: the header and any rows kept from an
// interrupted run), then appended to and flushed row by row.
absl::Status Mission::OpenLogs(const std::string& trajectory, const std::string& collisions) {
  for (const auto& [stream, name, content] :
       {std::tuple<std::ofstream*, const char*, std::string>{&trajectory_csv_, "trajectory.csv", trajectory},
        {&collisions_csv_, "collisions.csv", collisions.empty() ? kCollisionsHeader : collisions}}) {
    const std::string path = absl::StrCat(o_.out_dir, "/", name);
    RETURN_IF_ERROR(WriteFileAtomically(path, content.data(), content.size()));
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

// Images and predictions of an earlier mission in the same folder (our own
// file names only), so the folder describes this mission alone.
void Mission::RemoveStaleOutputs() {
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

absl::Status Mission::Finish() {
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
  result_.coverage = coverage();
  result_.out_dir = o_.out_dir;
  result_.report_path = o_.out_dir + "/report.json";
  if (o_.write_pictures && evaluator_ != nullptr) {
    const auto t0 = Clock::now();
    const std::string caption = absl::StrFormat("%s, path %.1f m, %d images, coverage %.1f %%", platform_.world,
                                                path_length_, static_cast<int>(result_.images),
                                                100.0 * coverage());
    keep(evaluator_->WritePictures(path_points_, capture_points_, caption, o_.out_dir + "/pictures"));
    pictures_ms_ = MsSince(t0);
  }
  result_.wall_time_s = MsSince(wall_start_) / 1000.0;
  keep(WriteReport(wall_s));
  Log(absl::StrFormat(
      "%s: %s. path %.1f m, flight %.1f s, %d images%s, %d planning cycles (%d without a trajectory), %d "
      "collisions, wall %.1f s",
      complete_ ? "complete" : "stopped", stop_reason_, path_length_, now(), static_cast<int>(result_.images),
      evaluator_ != nullptr ? absl::StrFormat(", coverage %.1f %%", 100.0 * coverage()) : std::string(), cycles_,
      static_cast<int>(failed_cycles_), static_cast<int>(collisions_.size()), result_.wall_time_s));
  Log(absl::StrCat("outputs in ", o_.out_dir, " (report.json, images/, colmap/, pictures/)"));
  return first;
}

// coverage_timeline.csv: coverage, path and images against mission time,
// every timeline_period_s and at the end.
absl::Status Mission::WriteTimeline() {
  timeline_.push_back({now(), path_length_, coverage(), static_cast<int64_t>(dataset_->images().size())});
  std::ofstream out(o_.out_dir + "/coverage_timeline.csv");
  out << "time_s,path_length_m,coverage,images\n";
  for (const TimelineRow& r : timeline_) {
    out << absl::StrFormat("%.2f,%.3f,%.5f,%d\n", r.time_s, r.path_m, r.coverage, r.images);
  }
  if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", o_.out_dir, "/coverage_timeline.csv"));
  return absl::OkStatus();
}

std::string Mission::MethodName() const {
  if (!o_.method.empty()) return o_.method;
  if (o_.plan) return "offline_plan";
  return absl::StrCat(PriorSourceName(o_.prior), o_.orbit_first ? "+orbit" : "");
}

// What the planner gave up on (MissionState.given_up), by reason.
void Mission::WriteGivenUp(JsonWriter* j) const {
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

absl::Status Mission::WriteReport(double wall_s) {
  JsonWriter j;
  j.BeginObject();
  j.Add("scene", platform_.world).Add("drone_id", o_.drone_id);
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
  // The path's shape (client/path_shape.h): height changes and turns round
  // the building, where a long flight's metres go.
  {
    const Bounds3d target = FromProto(config_.target_bounds());
    const PathShape shape = MeasurePathShape(path_points_, target.center().head<2>());
    j.BeginObject("path_shape");
    j.Add("horizontal_m", shape.horizontal_m).Add("climb_m", shape.climb_m).Add("descent_m", shape.descent_m);
    j.Add("vertical_reversals", static_cast<int64_t>(shape.vertical_reversals));
    j.Add("turns", shape.turns).Add("net_turns", shape.net_turns);
    j.Add("angular_reversals", static_cast<int64_t>(shape.angular_reversals));
    j.EndObject();
  }
  j.Add("predictions", static_cast<int64_t>(predictions_)).Add("spm_errors", spm_errors_);
  j.BeginObject("replan_triggers");
  for (const auto& [name, count] : triggers_) j.Add(name, count);
  j.EndObject();
  // How the planner's per-drone cache served the plans (PlannerTimings.map_cache):
  // behind a load balancer, what drone affinity buys.
  j.BeginObject("planner_map_cache");
  for (const auto& [name, count] : map_cache_) j.Add(name, count);
  j.EndObject();
  // The coverage of the true surface, where there is one to compare with.
  if (evaluator_ != nullptr) {
    evaluator_->Report(
        LowestViewableNormalZ(capture_pitch_, config_.capture_camera().vfov_rad(), kMaxViewIncidence_rad), &j);
  }
  j.Add("resumes", resumes_);
  j.Add("collisions", static_cast<int64_t>(collisions_.size()));
  j.BeginArray("collision_list");
  for (std::size_t i = 0; i < collisions_.size() && i < 20; ++i) {
    const Contact& c = collisions_[i];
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
  // Snapshots sent as deltas, and deltas the planner lacked the base of
  // (each followed by the whole map).
  j.Add("snapshot_deltas", snapshot_deltas_sent_).Add("snapshot_delta_misses", snapshot_delta_misses_);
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

}  // namespace predrecon::client::internal
