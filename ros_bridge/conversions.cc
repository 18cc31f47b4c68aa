#include "ros_bridge/conversions.h"

#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace predrecon::ros_bridge {

double YawOf(const geometry_msgs::Quaternion& q) {
  return std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

geometry_msgs::Quaternion YawQuaternion(double yaw_rad) {
  geometry_msgs::Quaternion q;
  q.w = std::cos(0.5 * yaw_rad);
  q.z = std::sin(0.5 * yaw_rad);
  return q;
}

client::VehicleState StateFromOdometry(const nav_msgs::Odometry& msg) {
  client::VehicleState s;
  s.time_s = msg.header.stamp.toSec();
  s.position_m = {msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z};
  s.yaw_rad = YawOf(msg.pose.pose.orientation);
  // The twist is in the body frame: rotate by yaw (a multirotor's roll and
  // pitch are small).
  const Eigen::Vector3d v_body(msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z);
  s.velocity_mps = Eigen::AngleAxisd(s.yaw_rad, Eigen::Vector3d::UnitZ()) * v_body;
  return s;
}

PinholeCamera CameraFromInfo(const sensor_msgs::CameraInfo& msg, double min_range_m, double max_range_m) {
  PinholeCamera c;
  c.width_px = static_cast<int>(msg.width);
  c.height_px = static_cast<int>(msg.height);
  c.fx = msg.K[0];
  c.fy = msg.K[4];
  c.cx = msg.K[2] + 0.5;
  c.cy = msg.K[5] + 0.5;
  c.min_range_m = min_range_m;
  c.max_range_m = max_range_m;
  return c;
}

absl::StatusOr<DepthFrame> DepthFrameFromImage(const sensor_msgs::Image& msg, const PinholeCamera& camera,
                                               const Eigen::Isometry3d& T_W_C) {
  if (static_cast<int>(msg.width) != camera.width_px || static_cast<int>(msg.height) != camera.height_px) {
    return absl::InvalidArgumentError(absl::StrCat("depth image ", msg.width, "x", msg.height,
                                                   " does not match camera_info ", camera.width_px, "x",
                                                   camera.height_px));
  }
  const bool metres = msg.encoding == "32FC1";
  const bool millimetres = msg.encoding == "16UC1";
  if (!metres && !millimetres) {
    return absl::InvalidArgumentError(absl::StrCat("depth encoding ", msg.encoding, " (32FC1 or 16UC1 expected)"));
  }
  const std::size_t pixel_bytes = metres ? 4 : 2;
  if (msg.step < msg.width * pixel_bytes || msg.data.size() < static_cast<std::size_t>(msg.step) * msg.height) {
    return absl::InvalidArgumentError(absl::StrCat("depth image data (", msg.data.size(), " bytes, step ", msg.step,
                                                   ") too small for ", msg.width, "x", msg.height));
  }
  DepthFrame frame;
  frame.camera = camera;
  frame.T_W_C = T_W_C;
  frame.depth_m.resize(static_cast<std::size_t>(camera.pixel_count()));
  for (int row = 0; row < camera.height_px; ++row) {
    const uint8_t* line = msg.data.data() + static_cast<std::size_t>(row) * msg.step;
    for (int col = 0; col < camera.width_px; ++col) {
      float z = 0.0f;
      if (metres) {
        std::memcpy(&z, line + 4 * col, 4);
      } else {
        uint16_t mm = 0;
        std::memcpy(&mm, line + 2 * col, 2);
        z = 0.001f * mm;
      }
      if (!std::isfinite(z) || z < camera.min_range_m || z > camera.max_range_m) z = 0.0f;
      frame.depth_m[static_cast<std::size_t>(row) * camera.width_px + col] = z;
    }
  }
  return frame;
}

const client::VehicleState& NearestState(const std::deque<client::VehicleState>& history, double time_s) {
  const client::VehicleState* nearest = &history.back();
  for (const client::VehicleState& s : history) {
    if (std::abs(s.time_s - time_s) < std::abs(nearest->time_s - time_s)) nearest = &s;
  }
  return *nearest;
}

}  // namespace predrecon::ros_bridge
