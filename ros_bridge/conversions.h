// ROS 1 messages to and from predrecon's types, shared by the live bridge
// (ros_platform.h) and the bag tool (replan_bag_main.cc).
//
// Frames: the odometry's parent frame is the world W (z up, metres); its
// twist is in the child (body) frame. Depth images are z-depth in the ROS
// optical frame (x right, y down, z forward), as core/camera.h's camera
// frame; ROS puts pixel centres at integers, core/camera.h at +0.5.
#pragma once

#include <deque>

#include <geometry_msgs/Quaternion.h>
#include <nav_msgs/Odometry.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include "absl/status/statusor.h"
#include "client/vehicle.h"
#include "core/camera.h"

namespace predrecon::ros_bridge {

double YawOf(const geometry_msgs::Quaternion& q);
geometry_msgs::Quaternion YawQuaternion(double yaw_rad);

// The vehicle's state from odometry; time_s is the stamp (ROS time).
client::VehicleState StateFromOdometry(const nav_msgs::Odometry& msg);

// The depth camera's intrinsics from its camera_info, with a usable range.
PinholeCamera CameraFromInfo(const sensor_msgs::CameraInfo& msg, double min_range_m, double max_range_m);

// A depth frame from a 32FC1 (metres) or 16UC1 (millimetres) image seen by
// `camera` at T_W_C; depths outside the camera's range become 0 (none).
// Errors: kInvalidArgument for another encoding or a size that is not the
// camera's.
absl::StatusOr<DepthFrame> DepthFrameFromImage(const sensor_msgs::Image& msg, const PinholeCamera& camera,
                                               const Eigen::Isometry3d& T_W_C);

// The state in `history` (not empty) whose time is nearest `time_s`.
const client::VehicleState& NearestState(const std::deque<client::VehicleState>& history, double time_s);

}  // namespace predrecon::ros_bridge
