// predrecon-ros-sim: the simulator as a ROS vehicle, for testing predrecon-ros
// (and any other stack) without a drone. It flies the UAV model in a scene,
// publishes /clock (simulated time, ~speed times the wall clock), odometry
// (nav_msgs/Odometry), a depth image (16UC1, millimetres) with its camera_info every
// depth_period_s, and follows the setpoints it gets (one-point
// trajectory_msgs/MultiDOFJointTrajectory on command/trajectory). Capture
// triggers (geometry_msgs/PoseStamped on capture_trigger) count towards the
// ground-truth coverage. It sets /predrecon_sim/target_min and target_max
// (the scene's target bounds) for the bridge, and on shutdown writes ~summary
// (JSON: collisions, coverage, captures, path, simulated time).
//
// Run with /use_sim_time true, so that the other nodes follow its clock.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <thread>

#include <ros/ros.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_msgs/Odometry.h>
#include <rosgraph_msgs/Clock.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <trajectory_msgs/MultiDOFJointTrajectory.h>

#include "absl/strings/str_format.h"
#include "client/mission.h"
#include "client/sim_platform.h"
#include "core/mission_config.h"
#include "eval/coverage.h"
#include "ros_bridge/conversions.h"
#include "ros_bridge/tool_setup.h"
#include "sim/building_generator.h"
#include "sim/renderer.h"
#include "sim/uav.h"

namespace {

constexpr char kUsage[] = "predrecon-ros-sim: the simulator as a ROS vehicle\n"
    "  predrecon-ros-sim [_param:=value ...]   (a ROS node; --print_params lists them)";
constexpr char kParams[] = R"(  ~scene (box_house), ~speed (1: simulated seconds per wall second), ~duration_s (0: until shut down),
  ~summary (a JSON file written on shutdown)
  publishes /clock, odometry, depth/image, depth/camera_info; subscribes command/trajectory, capture_trigger
  (docs/onboard.md))";

using predrecon::sim::ReferencePoint;

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-ros-sim: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  const int done =
      predrecon::ros_bridge::InitNode(argc, argv, kUsage, kParams, "ros_bridge/tool_setup.cc", "predrecon_sim");
  if (done >= 0) {
    return done;
  }
  ros::NodeHandle node;
  ros::NodeHandle params("~");
  namespace client = predrecon::client;

  std::string scene_name, summary_path;
  double speed = 1.0, duration_s = 0.0;
  params.param<std::string>("scene", scene_name, "box_house");
  params.param<std::string>("summary", summary_path, "");
  params.param("speed", speed, 1.0);
  params.param("duration_s", duration_s, 0.0);  // 0: until shut down
  if (!(speed > 0)) {
    std::cerr << "predrecon-ros-sim: ~speed must be > 0\n";
    return 2;
  }
  auto scene = predrecon::sim::LoadNamedScene(scene_name);
  if (!scene.ok()) return Fail(scene.status());
  auto world = predrecon::sim::Renderer::Create(*scene);
  if (!world.ok()) return Fail(world.status());

  // The cameras and limits a mission in this scene flies with (client/mission.h).
  client::MissionOptions options;
  options.config = client::MissionConfigForScene(*scene, predrecon::DefaultMissionConfig());
  const predrecon::v1::MissionConfig config = client::MissionConfigAsFlown(options);
  const client::SimVehicle::Options drone = client::SimVehicle::OptionsFor(config, options);
  auto coverage = predrecon::eval::CoverageEvaluator::Create(&*world, *scene, drone.capture_camera, options.coverage);
  if (!coverage.ok()) return Fail(coverage.status());
  const predrecon::Pose4 start = client::MissionStartPose(config, options.start_azimuth_rad, options.start_standoff_m);
  auto vehicle = client::SimVehicle::Create(&*world, drone, start);
  if (!vehicle.ok()) return Fail(vehicle.status());
  client::SimVehicle& sim = **vehicle;

  const predrecon::Bounds3d& b = scene->target_bounds;
  node.setParam("/predrecon_sim/target_min", std::vector<double>{b.min().x(), b.min().y(), b.min().z()});
  node.setParam("/predrecon_sim/target_max", std::vector<double>{b.max().x(), b.max().y(), b.max().z()});

  ReferencePoint command;
  command.position_m = start.position_m;
  command.yaw_rad = start.yaw_rad;
  double command_time_s = 0.0;
  int64_t captures = 0;
  // A setpoint older than 0.25 s is held still: its feed-forward is stale.
  sim.Track([&](double t) {
    ReferencePoint r = command;
    if (t - command_time_s > 0.25) r.velocity_mps.setZero();
    return r;
  });
  auto on_command = [&](const trajectory_msgs::MultiDOFJointTrajectory::ConstPtr& msg) {
    if (msg->points.empty() || msg->points[0].transforms.empty()) return;
    const auto& p = msg->points[0];
    command.position_m = {p.transforms[0].translation.x, p.transforms[0].translation.y, p.transforms[0].translation.z};
    command.yaw_rad = predrecon::ros_bridge::YawOf(p.transforms[0].rotation);
    command.velocity_mps.setZero();
    if (!p.velocities.empty()) command.velocity_mps = {p.velocities[0].linear.x, p.velocities[0].linear.y, p.velocities[0].linear.z};
    command_time_s = sim.now_s();
  };
  auto on_capture = [&](const geometry_msgs::PoseStamped::ConstPtr& msg) {
    const predrecon::Pose4 pose{{msg->pose.position.x, msg->pose.position.y, msg->pose.position.z},
                                predrecon::ros_bridge::YawOf(msg->pose.orientation)};
    coverage->AddView(predrecon::CameraPoseInWorld(pose, drone.capture_pitch_rad));
    ++captures;
  };
  ros::Subscriber command_sub =
      node.subscribe<trajectory_msgs::MultiDOFJointTrajectory>("command/trajectory", 10, on_command);
  ros::Subscriber capture_sub = node.subscribe<geometry_msgs::PoseStamped>("capture_trigger", 100, on_capture);
  ros::Publisher clock_pub = node.advertise<rosgraph_msgs::Clock>("/clock", 10);
  ros::Publisher odometry_pub = node.advertise<nav_msgs::Odometry>("odometry", 50);
  ros::Publisher depth_pub = node.advertise<sensor_msgs::Image>("depth/image", 4);
  ros::Publisher info_pub = node.advertise<sensor_msgs::CameraInfo>("depth/camera_info", 4);

  const double dt = options.sim_step_s;
  double path_m = 0.0;
  auto wall_next = std::chrono::steady_clock::now();
  while (ros::ok() && (duration_s <= 0 || sim.now_s() < duration_s)) {
    ros::spinOnce();
    const Eigen::Vector3d before = sim.state().position_m;
    if (absl::Status s = sim.Advance(dt); !s.ok()) return Fail(s);
    const client::VehicleState s = sim.state();
    path_m += (s.position_m - before).norm();
    const ros::Time stamp(s.time_s);
    rosgraph_msgs::Clock clock;
    clock.clock = stamp;
    clock_pub.publish(clock);

    nav_msgs::Odometry odometry;
    odometry.header.stamp = stamp;
    odometry.header.frame_id = "world";
    odometry.child_frame_id = "base_link";
    odometry.pose.pose.position.x = s.position_m.x();
    odometry.pose.pose.position.y = s.position_m.y();
    odometry.pose.pose.position.z = s.position_m.z();
    odometry.pose.pose.orientation = predrecon::ros_bridge::YawQuaternion(s.yaw_rad);
    const Eigen::Vector3d v_body = Eigen::AngleAxisd(-s.yaw_rad, Eigen::Vector3d::UnitZ()) * s.velocity_mps;
    odometry.twist.twist.linear.x = v_body.x();
    odometry.twist.twist.linear.y = v_body.y();
    odometry.twist.twist.linear.z = v_body.z();
    odometry_pub.publish(odometry);

    auto frames = sim.TakeFrames();  // one every depth_period_s
    if (!frames.ok()) return Fail(frames.status());
    for (const predrecon::DepthFrame& f : *frames) {
      const predrecon::DepthFrame* frame = &f;
      const predrecon::PinholeCamera& depth_camera = f.camera;
      sensor_msgs::CameraInfo info;
      info.header = odometry.header;
      info.header.frame_id = "depth_optical";
      info.width = static_cast<uint32_t>(depth_camera.width_px);
      info.height = static_cast<uint32_t>(depth_camera.height_px);
      // ROS puts pixel centres at integers, core/camera.h at +0.5.
      info.K = {depth_camera.fx, 0.0, depth_camera.cx - 0.5, 0.0, depth_camera.fy, depth_camera.cy - 0.5, 0.0, 0.0, 1.0};
      info.distortion_model = "plumb_bob";
      info.D = {0, 0, 0, 0, 0};
      sensor_msgs::Image image;
      image.header = info.header;
      image.width = info.width;
      image.height = info.height;
      // Millimetres in 16 bits, as most depth cameras' drivers publish.
      image.encoding = "16UC1";
      image.step = 2 * info.width;
      image.data.resize(static_cast<std::size_t>(image.step) * image.height);
      for (std::size_t i = 0; i < frame->depth_m.size(); ++i) {
        const uint16_t mm = static_cast<uint16_t>(std::clamp(std::lround(1000.0 * frame->depth_m[i]), 0L, 65535L));
        std::memcpy(image.data.data() + 2 * i, &mm, 2);
      }
      info_pub.publish(info);
      depth_pub.publish(image);
    }
    // Pace: dt of simulated time per dt / speed of wall time.
    wall_next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(dt / speed));
    std::this_thread::sleep_until(wall_next);
  }
  if (!summary_path.empty()) {
    std::ofstream out(summary_path);
    std::string list;
    for (const predrecon::sim::Collision& c : sim.uav().collisions()) {
      absl::StrAppendFormat(&list, "%s{\"time_s\": %.2f, \"x_m\": %.3f, \"y_m\": %.3f, \"z_m\": %.3f, \"with\": \"%s\"}",
                            list.empty() ? "" : ", ", c.time_s, c.position_m.x(), c.position_m.y(), c.position_m.z(),
                            c.is_ground ? "ground" : "building");
    }
    out << absl::StrFormat(
        "{\n  \"scene\": \"%s\",\n  \"collisions\": %d,\n  \"collision_list\": [%s],\n  \"coverage\": %.5f,\n"
        "  \"captures\": %d,\n  \"path_length_m\": %.3f,\n  \"sim_time_s\": %.2f\n}\n",
        scene->name, sim.uav().collision_count(), list, coverage->coverage(), static_cast<int>(captures), path_m,
        sim.now_s());
  }
  std::cout << absl::StrFormat("predrecon-ros-sim: %.1f s simulated, path %.1f m, %d collisions, %d captures, "
                               "coverage %.1f %%\n",
                               sim.now_s(), path_m, sim.uav().collision_count(), static_cast<int>(captures), 100 * coverage->coverage());
  return 0;
}
