// A vehicle behind ROS 1 as a mission platform (client/vehicle.h), for
// predrecon-ros: odometry (nav_msgs/Odometry) is the vehicle's state, a depth
// image with its camera_info (sensor_msgs/Image 32FC1 metres or 16UC1
// millimetres, sensor_msgs/CameraInfo) the depth source, ROS time the clock
// (the simulator's /clock under use_sim_time, else the wall). What the loop
// asks the vehicle to track goes out as a setpoint stream (one-point
// trajectory_msgs/MultiDOFJointTrajectory on command/trajectory, the shape
// rotors_simulator and many offboard controllers take, and
// geometry_msgs/PoseStamped on setpoint_position/local, mavros'), and as the
// whole reference ahead (MultiDOFJointTrajectory on trajectory). Each capture
// publishes a trigger (geometry_msgs/PoseStamped: when, and the drone's pose,
// seq the image's number); the map
// and the surface the planner covers go out as sensor_msgs/PointCloud2 for
// RViz. Topic names are ROS parameters (docs/onboard.md).
//
// Frames: the odometry's parent frame is the world W (z up, ENU, metres); the
// depth camera is mounted on the body with pitch `depth_pitch_rad` (x right, y
// down, z forward: the ROS optical frame). Thread-safety: the loop's thread
// only (callbacks run from Advance), but for the setpoint stream's own thread.
#pragma once

#include <atomic>
#include <deque>
#include <mutex>
#include <thread>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <ros/ros.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include "absl/status/statusor.h"
#include "client/vehicle.h"
#include "core/camera.h"

namespace predrecon::ros_bridge {

struct RosPlatformOptions {
  // Subscribed.
  std::string odometry_topic = "odometry";
  std::string depth_topic = "depth/image";
  std::string camera_info_topic = "depth/camera_info";
  // Published.
  std::string command_topic = "command/trajectory";
  std::string setpoint_topic = "setpoint_position/local";
  std::string trajectory_topic = "trajectory";
  std::string capture_topic = "capture_trigger";
  std::string map_topic = "map";
  std::string prediction_topic = "predicted_surface";
  std::string frame_id = "world";  // of what is published
  // The depth camera's mounting pitch and usable range.
  double depth_pitch_rad = 0.0;
  double depth_min_range_m = 0.2;
  double depth_max_range_m = 10.0;
  client::VehicleLimits limits{0.85, 1.0, 0.5};
  double setpoint_rate_hz = 20.0;
  // The whole reference ahead, sampled every trajectory_step_s for
  // trajectory_horizon_s, each time it changes.
  double trajectory_step_s = 0.2;
  double trajectory_horizon_s = 20.0;
  // How long to wait for the first odometry (wall seconds).
  double wait_for_odometry_s = 30.0;
};

class RosPlatform : public client::Vehicle,
                    public client::MissionClock,
                    public client::DepthSource,
                    public client::CaptureCamera,
                    public client::MissionListener {
 public:
  // Subscribes and advertises on `node`; waits for the first odometry.
  // Errors: kDeadlineExceeded when none comes in time.
  // The setpoint stream runs on a thread of its own from then on, so that it
  // goes on while the loop waits for the planner.
  static absl::StatusOr<std::unique_ptr<RosPlatform>> Create(ros::NodeHandle node, const RosPlatformOptions& options);
  ~RosPlatform() override;

  // Vehicle
  // Mission time is ROS time since Create (the odometry's stamps likewise).
  client::VehicleState state() const override;
  client::VehicleLimits limits() const override { return o_.limits; }
  void Track(Reference reference) override;
  // MissionClock: ROS time, seconds.
  double now_s() const override { return ros::Time::now().toSec() - t0_s_; }
  // Spins the callbacks until dt_s of ROS time passed.
  absl::Status Advance(double dt_s) override;
  // DepthSource: the frames received since the last call, each with the
  // camera pose from the odometry nearest its stamp.
  absl::StatusOr<std::vector<DepthFrame>> TakeFrames() override;
  // CaptureCamera: publishes the trigger; no pixels (the vehicle's own camera
  // takes the image on the trigger).
  absl::StatusOr<std::optional<ColorImage>> Take(const Pose4& pose, bool pixels) override;
  // MissionListener: the map and the surface M_P as point clouds.
  void OnPrediction(const PointCloud3f& surface) override;
  void OnCycle(const VoxelMap& map, const v1::PlanResponse* response) override;

  int64_t frames_received() const { return frames_received_; }

 private:
  RosPlatform(ros::NodeHandle node, const RosPlatformOptions& options) : node_(node), o_(options) {}
  void OnOdometry(const nav_msgs::Odometry::ConstPtr& msg);
  void OnDepth(const sensor_msgs::Image::ConstPtr& msg);
  void OnCameraInfo(const sensor_msgs::CameraInfo::ConstPtr& msg);
  void PublishSetpoint();
  void PublishReference();

  ros::NodeHandle node_;
  RosPlatformOptions o_;
  ros::Subscriber odometry_sub_, depth_sub_, info_sub_;
  ros::Publisher command_pub_, setpoint_pub_, trajectory_pub_, capture_pub_, map_pub_, prediction_pub_;
  double t0_s_ = 0.0;            // ROS time of mission time 0
  client::VehicleState state_;   // the last odometry, time_s in ROS time
  bool have_state_ = false;
  std::deque<client::VehicleState> history_;  // recent odometry (ROS time), oldest first
  std::optional<PinholeCamera> camera_;
  std::vector<DepthFrame> frames_;
  int64_t frames_received_ = 0;
  std::mutex reference_mutex_;
  Reference reference_;  // guarded by reference_mutex_
  std::atomic<bool> streaming_{false};
  std::thread streamer_;
  int64_t captures_ = 0;
};

}  // namespace predrecon::ros_bridge
