#include "ros_bridge/ros_platform.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include <geometry_msgs/PoseStamped.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/point_cloud2_iterator.h>
#include <trajectory_msgs/MultiDOFJointTrajectory.h>

#include "absl/strings/str_cat.h"
#include "core/voxel_map.h"
#include "ros_bridge/conversions.h"

namespace predrecon::ros_bridge {
namespace {

trajectory_msgs::MultiDOFJointTrajectoryPoint TrajectoryPoint(const ReferencePoint& r, double from_start_s) {
  trajectory_msgs::MultiDOFJointTrajectoryPoint point;
  geometry_msgs::Transform t;
  t.translation.x = r.position_m.x();
  t.translation.y = r.position_m.y();
  t.translation.z = r.position_m.z();
  t.rotation = YawQuaternion(r.yaw_rad);
  point.transforms.push_back(t);
  geometry_msgs::Twist v;
  v.linear.x = r.velocity_mps.x();
  v.linear.y = r.velocity_mps.y();
  v.linear.z = r.velocity_mps.z();
  point.velocities.push_back(v);
  point.accelerations.emplace_back();
  point.time_from_start = ros::Duration(from_start_s);
  return point;
}

sensor_msgs::PointCloud2 Cloud(const std::vector<Eigen::Vector3f>& points, const std::string& frame_id) {
  sensor_msgs::PointCloud2 cloud;
  cloud.header.stamp = ros::Time::now();
  cloud.header.frame_id = frame_id;
  sensor_msgs::PointCloud2Modifier modifier(cloud);
  modifier.setPointCloud2FieldsByString(1, "xyz");
  modifier.resize(points.size());
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x"), y(cloud, "y"), z(cloud, "z");
  for (const Eigen::Vector3f& p : points) {
    *x = p.x();
    *y = p.y();
    *z = p.z();
    ++x, ++y, ++z;
  }
  return cloud;
}

}  // namespace

absl::StatusOr<std::unique_ptr<RosPlatform>> RosPlatform::Create(ros::NodeHandle node,
                                                                  const RosPlatformOptions& options) {
  std::unique_ptr<RosPlatform> p(new RosPlatform(node, options));
  const RosPlatformOptions& o = p->o_;
  p->odometry_sub_ = node.subscribe(o.odometry_topic, 50, &RosPlatform::OnOdometry, p.get());
  p->depth_sub_ = node.subscribe(o.depth_topic, 4, &RosPlatform::OnDepth, p.get());
  p->info_sub_ = node.subscribe(o.camera_info_topic, 4, &RosPlatform::OnCameraInfo, p.get());
  p->command_pub_ = node.advertise<trajectory_msgs::MultiDOFJointTrajectory>(o.command_topic, 10);
  p->setpoint_pub_ = node.advertise<geometry_msgs::PoseStamped>(o.setpoint_topic, 10);
  p->trajectory_pub_ = node.advertise<trajectory_msgs::MultiDOFJointTrajectory>(o.trajectory_topic, 2, true);
  p->capture_pub_ = node.advertise<geometry_msgs::PoseStamped>(o.capture_topic, 100);
  p->map_pub_ = node.advertise<sensor_msgs::PointCloud2>(o.map_topic, 1, true);
  p->prediction_pub_ = node.advertise<sensor_msgs::PointCloud2>(o.prediction_topic, 1, true);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(o.wait_for_odometry_s);
  while (!p->have_state_ && ros::ok() && std::chrono::steady_clock::now() < deadline) {
    ros::spinOnce();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!p->have_state_) {
    return absl::DeadlineExceededError(absl::StrCat("no odometry on ", node.resolveName(o.odometry_topic), " within ",
                                                    o.wait_for_odometry_s, " s"));
  }
  p->t0_s_ = ros::Time::now().toSec();
  p->reference_ = HoldReference(p->state_.pose());
  p->streaming_ = true;
  p->streamer_ = std::thread([raw = p.get()] {
    const auto period = std::chrono::duration<double>(1.0 / raw->o_.setpoint_rate_hz);
    auto next = std::chrono::steady_clock::now();
    while (raw->streaming_ && ros::ok()) {
      raw->PublishSetpoint();
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
  });
  return p;
}

RosPlatform::~RosPlatform() {
  streaming_ = false;
  if (streamer_.joinable()) streamer_.join();
}

client::VehicleState RosPlatform::state() const {
  client::VehicleState s = state_;
  s.time_s -= t0_s_;
  return s;
}

void RosPlatform::OnOdometry(const nav_msgs::Odometry::ConstPtr& msg) {
  state_ = StateFromOdometry(*msg);
  have_state_ = true;
  history_.push_back(state_);
  while (history_.size() > 400) history_.pop_front();
}

void RosPlatform::OnCameraInfo(const sensor_msgs::CameraInfo::ConstPtr& msg) {
  camera_ = CameraFromInfo(*msg, o_.depth_min_range_m, o_.depth_max_range_m);
}

void RosPlatform::OnDepth(const sensor_msgs::Image::ConstPtr& msg) {
  if (!camera_ || history_.empty()) return;
  // The camera pose: the odometry nearest the frame's stamp.
  const client::VehicleState& at = NearestState(history_, msg->header.stamp.toSec());
  auto frame = DepthFrameFromImage(*msg, *camera_, CameraPoseInWorld(at.pose(), o_.depth_pitch_rad));
  if (!frame.ok()) {
    ROS_WARN_THROTTLE(5.0, "predrecon-ros: %s; frame dropped", std::string(frame.status().message()).c_str());
    return;
  }
  frames_.push_back(std::move(*frame));
  ++frames_received_;
}

void RosPlatform::Track(Reference reference) {
  {
    std::lock_guard<std::mutex> lock(reference_mutex_);
    reference_ = std::move(reference);
  }
  PublishReference();
  PublishSetpoint();
}

void RosPlatform::PublishSetpoint() {
  const double now = now_s();
  ReferencePoint r;
  {
    std::lock_guard<std::mutex> lock(reference_mutex_);
    r = reference_(now);
  }
  trajectory_msgs::MultiDOFJointTrajectory command;
  command.header.stamp = ros::Time(t0_s_ + now);
  command.header.frame_id = o_.frame_id;
  command.points.push_back(TrajectoryPoint(r, 0.0));
  command_pub_.publish(command);
  geometry_msgs::PoseStamped pose;
  pose.header = command.header;
  pose.pose.position.x = r.position_m.x();
  pose.pose.position.y = r.position_m.y();
  pose.pose.position.z = r.position_m.z();
  pose.pose.orientation = YawQuaternion(r.yaw_rad);
  setpoint_pub_.publish(pose);
}

void RosPlatform::PublishReference() {
  const double now = now_s();
  trajectory_msgs::MultiDOFJointTrajectory trajectory;
  trajectory.header.stamp = ros::Time(t0_s_ + now);
  trajectory.header.frame_id = o_.frame_id;
  {
    std::lock_guard<std::mutex> lock(reference_mutex_);
    for (double s = 0.0; s <= o_.trajectory_horizon_s + 1e-9; s += o_.trajectory_step_s) {
      trajectory.points.push_back(TrajectoryPoint(reference_(now + s), s));
    }
  }
  trajectory_pub_.publish(trajectory);
}

absl::Status RosPlatform::Advance(double dt_s) {
  const double until = now_s() + dt_s;
  while (ros::ok()) {
    ros::spinOnce();
    if (now_s() >= until) return absl::OkStatus();
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  return absl::CancelledError("ROS is shutting down");
}

absl::StatusOr<std::vector<DepthFrame>> RosPlatform::TakeFrames() {
  std::vector<DepthFrame> frames = std::move(frames_);
  frames_.clear();
  return frames;
}

absl::StatusOr<std::optional<ColorImage>> RosPlatform::Take(const Pose4& pose, bool pixels) {
  geometry_msgs::PoseStamped trigger;
  trigger.header.stamp = ros::Time(t0_s_ + now_s());
  trigger.header.frame_id = o_.frame_id;
  trigger.header.seq = static_cast<uint32_t>(captures_++);
  trigger.pose.position.x = pose.position_m.x();
  trigger.pose.position.y = pose.position_m.y();
  trigger.pose.position.z = pose.position_m.z();
  trigger.pose.orientation = YawQuaternion(pose.yaw_rad);
  capture_pub_.publish(trigger);
  return std::optional<ColorImage>();
}

void RosPlatform::OnPrediction(const PointCloud3f& surface) {
  prediction_pub_.publish(Cloud(surface.points_m, o_.frame_id));
}

void RosPlatform::OnCycle(const VoxelMap& map, const v1::PlanResponse* response) {
  if (map_pub_.getNumSubscribers() > 0) map_pub_.publish(Cloud(map.SurfacePoints(false).points_m, o_.frame_id));
}

}  // namespace predrecon::ros_bridge
