// predrecon-replan-bag: offline replanning on a flight recorded by another
// stack. It reads a rosbag with depth images, their camera_info and
// odometry, rebuilds the map along the flight (the same depth integration as
// a mission), and at chosen times asks the planner what it would fly from
// there: the map, the drone's state then and, in coverage mode, the SPM's
// prediction of the map's surface. The plans go to --out as a recorded
// mission (mission.prmission: predrecon-replan and the Python client read
// it), a summary per replan (replans.json) and the map (map.ply).
//
//   predrecon-replan-bag --bag=flight.bag --target_min=-4,-3,0 --target_max=4,3,5 --at=20,40,60
//   predrecon-replan-bag --bag=flight.bag ... --every=10 --planner=10.0.0.5:50051
#include <algorithm>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "client/mission.h"
#include "client/report.h"
#include "client/services.h"
#include "core/cli.h"
#include "core/depth_integrator.h"
#include "core/mission_config.h"
#include "core/point_cloud_io.h"
#include "core/proto_convert.h"
#include "core/recorded_mission.h"
#include "core/snapshot_codec.h"
#include "core/voxel_map.h"
#include "ros_bridge/bag_reader.h"
#include "ros_bridge/conversions.h"
#include "ros_bridge/tool_setup.h"
#include "spm_service/inference_engine.h"

ABSL_FLAG(std::string, bag, "", "the rosbag to read (required)");
ABSL_FLAG(std::string, odometry_topic, "/odometry", "nav_msgs/Odometry topic");
ABSL_FLAG(std::string, depth_topic, "/depth/image", "sensor_msgs/Image depth topic (32FC1 metres or 16UC1 mm)");
ABSL_FLAG(std::string, camera_info_topic, "/depth/camera_info", "sensor_msgs/CameraInfo of the depth camera");
ABSL_FLAG(std::string, target_min, "", "the building's bounds, lower corner x,y,z in metres (required)");
ABSL_FLAG(std::string, target_max, "", "the building's bounds, upper corner x,y,z in metres (required)");
ABSL_FLAG(std::string, config, "", "a MissionConfig textproto (empty: the defaults)");
ABSL_FLAG(std::string, at, "", "replan at these times, seconds from the bag's first message (comma-separated)");
ABSL_FLAG(double, every, 0.0, "or: replan every this many seconds of the bag");
ABSL_FLAG(double, depth_pitch_rad, 0.0, "the depth camera's mounting pitch (> 0 looks up)");
ABSL_FLAG(std::string, planner, "", "the planner's address (empty: embedded)");
ABSL_FLAG(std::string, spm, "", "the SPM's address (empty: embedded with --spm_weights; \"none\": explore)");
ABSL_FLAG(std::string, spm_weights, "models/spm.weights", "weights of the embedded SPM");
ABSL_FLAG(std::string, out, "out/replan_bag", "output folder");
ABSL_FLAG(std::string, drone_id, "bag", "drone_id of the requests");

namespace {

namespace client = predrecon::client;
namespace bridge = predrecon::ros_bridge;
namespace v1 = predrecon::v1;

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-replan-bag: " << status << "\n";
  return 1;
}

bool ParseList(const std::string& text, std::vector<double>* out) {
  out->clear();
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v)) return false;
    out->push_back(v);
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "predrecon-replan-bag: replans on a rosbag of depth images and odometry\n"
                              "  predrecon-replan-bag --bag=FILE --target_min=X,Y,Z --target_max=X,Y,Z --at=T,...",
                              "ros_bridge/replan_bag_main.cc");
  const std::string bag_path = absl::GetFlag(FLAGS_bag);
  std::vector<double> lo, hi, times;
  if (bag_path.empty()) return Fail(absl::InvalidArgumentError("--bag: required"));
  if (!ParseList(absl::GetFlag(FLAGS_target_min), &lo) || !ParseList(absl::GetFlag(FLAGS_target_max), &hi) ||
      lo.size() != 3 || hi.size() != 3) {
    return Fail(absl::InvalidArgumentError("--target_min, --target_max: x,y,z each (the building's bounds, metres)"));
  }
  if (!ParseList(absl::GetFlag(FLAGS_at), &times)) return Fail(absl::InvalidArgumentError("--at: numbers, comma-separated"));
  const double every = absl::GetFlag(FLAGS_every);
  if (times.empty() && !(every > 0)) return Fail(absl::InvalidArgumentError("--at or --every: when to replan"));
  std::sort(times.begin(), times.end());

  auto base = absl::GetFlag(FLAGS_config).empty() ? absl::StatusOr<v1::MissionConfig>(predrecon::DefaultMissionConfig())
                                                  : predrecon::LoadMissionConfig(absl::GetFlag(FLAGS_config));
  if (!base.ok()) return Fail(base.status());
  client::MissionOptions options;
  options.config = client::MissionConfigForTarget(
      predrecon::Bounds3d(Eigen::Vector3d(lo[0], lo[1], lo[2]), Eigen::Vector3d(hi[0], hi[1], hi[2])), *base);
  const v1::MissionConfig config = client::MissionConfigAsFlown(options);

  predrecon::VoxelMapOptions map_options;
  map_options.resolution_m = options.map_resolution_m;
  map_options.bounds_m = client::MissionMapBounds(config, options.map_margin_m);
  auto map = predrecon::VoxelMap::Create(map_options);
  if (!map.ok()) return Fail(map.status());
  predrecon::DepthIntegrator integrator;

  // The services.
  client::ServiceOptions service_options;
  service_options.planner_address = absl::GetFlag(FLAGS_planner);
  service_options.spm_address = absl::GetFlag(FLAGS_spm) == "none" ? "" : absl::GetFlag(FLAGS_spm);
  const bool explore = absl::GetFlag(FLAGS_spm) == "none";
  std::unique_ptr<predrecon::spm::InferenceEngine> engine;
  if (!explore && service_options.spm_address.empty()) {
    auto created = bridge::EmbeddedSpm(absl::GetFlag(FLAGS_spm_weights));
    if (!created.ok()) return Fail(created.status());
    engine = std::move(*created);
    service_options.predictor = engine.get();
  }
  auto services = client::MissionServices::Connect(service_options);
  if (!services.ok()) return Fail(services.status());

  const std::string out = absl::GetFlag(FLAGS_out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return Fail(absl::UnavailableError(absl::StrCat("cannot create ", out, ": ", ec.message())));
  v1::RecordedMissionHeader header;
  header.set_format_version(1);
  header.set_drone_id(absl::GetFlag(FLAGS_drone_id));
  header.set_scene(std::filesystem::path(bag_path).filename().string());
  header.set_method(absl::StrCat("replanned from a rosbag (planner ", (*services)->planner_endpoint(), ")"));
  header.set_created_unix_ms(absl::ToUnixMillis(absl::Now()));
  header.set_writer("predrecon-replan-bag 0.1.0");
  *header.mutable_config() = config;
  auto recorder = predrecon::RecordedMissionWriter::Create(out + "/mission.prmission", header);
  if (!recorder.ok()) return Fail(recorder.status());

  const std::string odometry_topic = absl::GetFlag(FLAGS_odometry_topic);
  const std::string depth_topic = absl::GetFlag(FLAGS_depth_topic);
  const std::string info_topic = absl::GetFlag(FLAGS_camera_info_topic);
  auto messages = bridge::ReadBag(bag_path, {odometry_topic, depth_topic, info_topic});
  if (!messages.ok()) return Fail(messages.status());
  if (messages->empty()) {
    return Fail(absl::NotFoundError(absl::StrCat(bag_path, ": none of the topics ", odometry_topic, ", ", depth_topic,
                                                 ", ", info_topic, " is in the bag")));
  }
  const double t0 = messages->front().time.toSec();
  const double length_s = messages->back().time.toSec() - t0;
  if (times.empty()) {
    for (double t = every; t <= length_s + 1e-9; t += every) times.push_back(t);
  }
  std::cout << absl::StrFormat("[replan-bag] %s: %.1f s, %d messages; replanning at %d times\n", bag_path, length_s,
                               static_cast<int>(messages->size()), static_cast<int>(times.size()));

  std::deque<client::VehicleState> history;
  std::optional<predrecon::PinholeCamera> camera;
  int64_t frames = 0, dropped = 0;
  std::size_t next = 0;
  client::JsonWriter json;
  json.BeginObject().Add("bag", bag_path).Add("length_s", length_s).BeginArray("replans");
  v1::MissionState state;
  v1::Vec3 last_direction;
  int cycle = 0;
  // One replan at bag time t (seconds from the start), from the map so far.
  auto replan = [&](double t) -> absl::Status {
    if (history.empty()) return absl::FailedPreconditionError(absl::StrFormat("t %.1f s: no odometry yet", t));
    const client::VehicleState& s = history.back();
    v1::RecordedPlanningCycle record;
    v1::PlanRequest& request = *record.mutable_plan_request();
    request.set_drone_id(absl::GetFlag(FLAGS_drone_id));
    request.set_request_id(absl::StrCat("bag-", cycle));
    auto snapshot = predrecon::EncodeSnapshot(map->ToSnapshotContent());
    if (!snapshot.ok()) return snapshot.status();
    *request.mutable_map() = std::move(*snapshot);
    *request.mutable_pose() = predrecon::ToProto(s.pose());
    predrecon::ToProto(s.velocity_mps, request.mutable_velocity_mps());
    *request.mutable_config() = config;
    *request.mutable_last_global_direction() = last_direction;
    *request.mutable_state() = state;
    request.set_time_s(t);
    request.set_mode(v1::PLAN_MODE_EXPLORATION);
    if (!explore) {
      v1::PredictRequest& predict = *record.mutable_predict_request();
      predict.set_drone_id(request.drone_id());
      predict.set_request_id(absl::StrCat("bag-predict-", cycle));
      *predict.mutable_partial_surface() =
          predrecon::ToProto(predrecon::Downsample(map->SurfacePoints(false), options.spm_input_points, cycle));
      *predict.mutable_pose() = request.pose();
      auto predicted = (*services)->Predict(predict, absl::Seconds(options.predict_timeout_s));
      if (predicted.ok() && !predicted->predicted_surface().xyz_f32le().empty()) {
        *request.mutable_predicted_surface() = predicted->predicted_surface();
        request.set_mode(v1::PLAN_MODE_COVERAGE);
        *record.mutable_predict_response() = *predicted;
      }
    }
    record.set_cycle(cycle);
    record.set_time_s(t);
    *record.mutable_true_pose() = request.pose();
    auto response = (*services)->Plan(request, absl::Seconds(options.plan_timeout_s));
    json.BeginObject().Add("time_s", t).Add("cycle", cycle).Add("depth_frames", frames);
    json.Add("x_m", s.position_m.x()).Add("y_m", s.position_m.y()).Add("z_m", s.position_m.z());
    json.Add("mode", request.mode() == v1::PLAN_MODE_COVERAGE ? "coverage" : "exploration");
    if (response.ok()) {
      *record.mutable_plan_response() = *response;
      state = response->state();
      if (response->status() == v1::PLAN_STATUS_OK) last_direction = response->global_direction();
      json.Add("status", v1::PlanStatus_Name(response->status())).Add("message", response->message());
      json.Add("trajectory_s", response->trajectory().duration_s());
      json.Add("local_waypoints", static_cast<int64_t>(response->local_path_size()));
      json.Add("uncovered_points", static_cast<int64_t>(response->uncovered().total_points()));
      std::cout << absl::StrFormat("[replan-bag] t %6.1f s, %d frames: %s, trajectory %.1f s, %d waypoints (%s)\n", t,
                                   static_cast<int>(frames), v1::PlanStatus_Name(response->status()),
                                   response->trajectory().duration_s(), response->local_path_size(),
                                   response->message().substr(0, 120));
    } else {
      json.Add("status", "error").Add("message", response.status().ToString());
      std::cout << absl::StrFormat("[replan-bag] t %6.1f s: %s\n", t, response.status().ToString());
    }
    json.EndObject();
    ++cycle;
    return (*recorder)->Append(record);
  };

  for (const bridge::BagMessage& m : *messages) {
    const double t = m.time.toSec() - t0;
    while (next < times.size() && times[next] <= t) {
      if (absl::Status s = replan(times[next]); !s.ok()) std::cerr << "[replan-bag] " << s << "\n";
      ++next;
    }
    if (m.topic == odometry_topic) {
      auto odometry = bridge::ReadAs<nav_msgs::Odometry>(m);
      if (!odometry.ok()) return Fail(odometry.status());
      history.push_back(bridge::StateFromOdometry(*odometry));
      while (history.size() > 400) history.pop_front();
    } else if (m.topic == info_topic) {
      auto info = bridge::ReadAs<sensor_msgs::CameraInfo>(m);
      if (!info.ok()) return Fail(info.status());
      camera = bridge::CameraFromInfo(*info, config.depth_camera().min_range_m(), config.depth_camera().max_range_m());
    } else if (m.topic == depth_topic) {
      auto image = bridge::ReadAs<sensor_msgs::Image>(m);
      if (!image.ok()) return Fail(image.status());
      if (!camera || history.empty()) {
        ++dropped;
        continue;
      }
      const client::VehicleState& at = bridge::NearestState(history, image->header.stamp.toSec());
      auto frame = bridge::DepthFrameFromImage(
          *image, *camera, predrecon::CameraPoseInWorld(at.pose(), absl::GetFlag(FLAGS_depth_pitch_rad)));
      if (!frame.ok()) {
        if (dropped++ == 0) std::cerr << "[replan-bag] " << frame.status() << " (and so on)\n";
        continue;
      }
      if (absl::Status s = integrator.Integrate(*frame, &*map); !s.ok()) return Fail(s);
      ++frames;
    }
  }
  for (; next < times.size(); ++next) {
    if (absl::Status s = replan(times[next]); !s.ok()) std::cerr << "[replan-bag] " << s << "\n";
  }
  json.EndArray().Add("depth_frames", frames).Add("dropped_frames", dropped).EndObject();
  std::ofstream(out + "/replans.json") << json.str();
  if (absl::Status s = (*recorder)->Close(); !s.ok()) return Fail(s);
  if (absl::Status s = predrecon::WritePly(out + "/map.ply", map->SurfacePoints(true)); !s.ok()) return Fail(s);
  std::cout << absl::StrFormat("[replan-bag] %d depth frames into the map (%d dropped), %d replans: %s/replans.json, "
                               "%s/mission.prmission, %s/map.ply\n",
                               static_cast<int>(frames), static_cast<int>(dropped), cycle, out, out, out);
  return cycle > 0 ? 0 : 1;
}
