// predrecon-ros: the mission loop on a vehicle behind ROS 1. It subscribes to
// a depth image with its camera_info and to odometry, integrates the map
// onboard, calls the SPM and the planner over gRPC (remote, or embedded in the
// process), and publishes the setpoints to track, the trajectory ahead, the
// capture triggers, and the map and predicted surface for RViz. The mission
// ends as any does (COMPLETE, a budget); its outputs (report.json, the
// recorded mission, trajectory.csv, map.ply) go to ~out_dir.
//
//   predrecon-ros _target_min:="[-4,-3,0]" _target_max:="[4,3,5]"
//   predrecon-ros _planner:=10.0.0.5:50051 _spm:=10.0.0.5:50051 ...
//
// Parameters (private, ~name) and topics: docs/onboard.md.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <ros/ros.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/mission.h"
#include "client/services.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "ros_bridge/ros_platform.h"
#include "ros_bridge/tool_setup.h"
#include "spm_service/inference_engine.h"

namespace {

constexpr char kUsage[] = "predrecon-ros: the mission loop on a vehicle behind ROS 1\n"
    "  predrecon-ros [_param:=value ...]   (a ROS node; --print_params lists them)";
constexpr char kParams[] = R"(  ~target_min, ~target_max   the building's bounds x,y,z (required)
  ~config                    a MissionConfig textproto (default: the shipped defaults)
  ~planner, ~spm             service addresses (default: embedded)
  ~spm_weights               embedded SPM weights (default models/spm.weights; "none": explore)
  ~drone_id, ~out_dir, ~site, ~max_flight_time_s, ~max_path_length_m, ~progress_period_s
  ~odometry_topic (odometry), ~depth_topic (depth/image), ~camera_info_topic (depth/camera_info)
  ~command_topic (command/trajectory), ~setpoint_topic (setpoint_position/local),
  ~trajectory_topic (trajectory), ~capture_topic (capture_trigger), ~frame_id (world)
  ~depth_pitch_rad, ~depth_min_range_m, ~depth_max_range_m, ~setpoint_rate_hz, ~wait_for_odometry_s
  (docs/onboard.md))";

// A 3-vector parameter: a list of numbers (from a launch file or rosparam), or
// a string "x,y,z" or "[x, y, z]" (from the command line, _name:=...).
bool GetVector3(const ros::NodeHandle& params, const std::string& name, std::vector<double>* out) {
  if (params.getParam(name, *out)) return out->size() == 3;
  std::string text;
  if (!params.getParam(name, text)) return false;
  out->clear();
  for (absl::string_view part : absl::StrSplit(text, absl::ByAnyChar("[], "), absl::SkipEmpty())) {
    double v = 0;
    if (!absl::SimpleAtod(part, &v)) return false;
    out->push_back(v);
  }
  return out->size() == 3;
}

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-ros: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  const int done =
      predrecon::ros_bridge::InitNode(argc, argv, kUsage, kParams, "ros_bridge/tool_setup.cc", "predrecon_ros");
  if (done >= 0) {
    return done;
  }
  ros::NodeHandle node;
  ros::NodeHandle params("~");
  namespace client = predrecon::client;
  namespace bridge = predrecon::ros_bridge;

  // The building: its bounds, in the odometry's world frame.
  std::vector<double> lo, hi;
  if (!GetVector3(params, "target_min", &lo) || !GetVector3(params, "target_max", &hi)) {
    std::cerr << "predrecon-ros: ~target_min and ~target_max (3 numbers each, metres) are required: the building's "
                 "bounds in the world frame\n";
    return 2;
  }
  const predrecon::Bounds3d target(Eigen::Vector3d(lo[0], lo[1], lo[2]), Eigen::Vector3d(hi[0], hi[1], hi[2]));
  if (!(target.sizes().array() > 0).all()) {
    std::cerr << "predrecon-ros: ~target_min must be below ~target_max on every axis\n";
    return 2;
  }
  std::string config_path;
  params.param<std::string>("config", config_path, "");
  absl::StatusOr<predrecon::v1::MissionConfig> base =
      config_path.empty() ? absl::StatusOr<predrecon::v1::MissionConfig>(predrecon::DefaultMissionConfig())
                          : predrecon::LoadMissionConfig(config_path);
  if (!base.ok()) return Fail(base.status());

  client::MissionOptions options;
  params.param<std::string>("drone_id", options.drone_id, "drone-1");
  params.param<std::string>("out_dir", options.out_dir, "out/ros_mission");
  params.param("max_flight_time_s", options.max_flight_time_s, 900.0);
  params.param("max_path_length_m", options.max_path_length_m, 2000.0);
  params.param("progress_period_s", options.progress_period_s, 10.0);
  options.capture.write_images = false;  // the vehicle's camera takes them on the trigger
  options.write_pictures = false;        // no ground truth to draw over
  options.prediction_every = 0;
  options.config = client::MissionConfigForTarget(target, *base);
  if (absl::Status s = options.Validate(); !s.ok()) return Fail(s);
  const predrecon::v1::MissionConfig flown = client::MissionConfigAsFlown(options);

  bridge::RosPlatformOptions platform_options;
  params.param<std::string>("odometry_topic", platform_options.odometry_topic, platform_options.odometry_topic);
  params.param<std::string>("depth_topic", platform_options.depth_topic, platform_options.depth_topic);
  params.param<std::string>("camera_info_topic", platform_options.camera_info_topic,
                            platform_options.camera_info_topic);
  params.param<std::string>("command_topic", platform_options.command_topic, platform_options.command_topic);
  params.param<std::string>("setpoint_topic", platform_options.setpoint_topic, platform_options.setpoint_topic);
  params.param<std::string>("trajectory_topic", platform_options.trajectory_topic, platform_options.trajectory_topic);
  params.param<std::string>("capture_topic", platform_options.capture_topic, platform_options.capture_topic);
  params.param<std::string>("frame_id", platform_options.frame_id, platform_options.frame_id);
  params.param("depth_pitch_rad", platform_options.depth_pitch_rad, flown.depth_camera().pitch_rad());
  params.param("depth_min_range_m", platform_options.depth_min_range_m, flown.depth_camera().min_range_m());
  params.param("depth_max_range_m", platform_options.depth_max_range_m, flown.depth_camera().max_range_m());
  params.param("setpoint_rate_hz", platform_options.setpoint_rate_hz, platform_options.setpoint_rate_hz);
  params.param("wait_for_odometry_s", platform_options.wait_for_odometry_s, platform_options.wait_for_odometry_s);
  platform_options.limits.v_max_mps = flown.limits().max_velocity_mps();
  platform_options.limits.a_max_mps2 = flown.limits().max_acceleration_mps2();
  platform_options.limits.yaw_rate_max_radps = flown.limits().max_yaw_rate_radps();

  // The services: remote when an address is given, else in this process.
  client::ServiceOptions service_options;
  params.param<std::string>("planner", service_options.planner_address, "");
  params.param<std::string>("spm", service_options.spm_address, "");
  std::string weights;
  params.param<std::string>("spm_weights", weights, "models/spm.weights");
  std::unique_ptr<predrecon::spm::InferenceEngine> engine;
  if (service_options.spm_address.empty() && weights != "none" && std::filesystem::exists(weights)) {
    auto created = bridge::EmbeddedSpm(weights);
    if (!created.ok()) return Fail(created.status());
    engine = std::move(*created);
    service_options.predictor = engine.get();
  }
  auto services = client::MissionServices::Connect(service_options);
  if (!services.ok()) return Fail(services.status());

  ROS_INFO("predrecon-ros: waiting for odometry on %s", node.resolveName(platform_options.odometry_topic).c_str());
  auto platform = bridge::RosPlatform::Create(node, platform_options);
  if (!platform.ok()) return Fail(platform.status());
  client::MissionPlatform mission_platform;
  mission_platform.world = "ros";
  params.param<std::string>("site", mission_platform.world, "ros");
  mission_platform.vehicle = platform->get();
  mission_platform.clock = platform->get();
  mission_platform.depth = platform->get();
  mission_platform.camera = platform->get();
  mission_platform.listener = platform->get();
  options.log = [](const std::string& line) { ROS_INFO("%s", line.c_str()); };

  auto result = client::FlyMission(mission_platform, options, services->get());
  if (!result.ok()) return Fail(result.status());
  ROS_INFO("predrecon-ros: %s (%s); path %.1f m, %ld planning cycles, %ld depth frames; report %s",
           result->completed ? "complete" : "stopped", result->stop_reason.c_str(), result->path_length_m,
           static_cast<long>(result->planning_cycles), static_cast<long>((*platform)->frames_received()),
           result->report_path.c_str());
  return 0;
}
