// A reader of ROS bag files (format 2.0, uncompressed chunks: what `rosbag
// record` writes by default), for predrecon-replan-bag. Debian's librosbag
// cannot be compiled against (its headers include a ROS 2 pluginlib), so this
// reads the records itself; messages are deserialized with roscpp's own
// serialization (ReadAs).
//
// Format: http://wiki.ros.org/Bags/Format/2.0. Thread-safety: none.
#pragma once

#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <ros/serialization.h>
#include <ros/time.h>

#include "absl/status/statusor.h"

namespace predrecon::ros_bridge {

struct BagMessage {
  ros::Time time;      // when it was recorded
  std::string topic;
  std::string type;    // e.g. "sensor_msgs/Image"
  std::vector<uint8_t> data;  // the serialized message
};

// The messages on `topics` (all when empty), ordered by record time (ties in
// file order). Errors: kNotFound for a missing file; kInvalidArgument for a
// file that is not a bag 2.0 or is cut short; kUnimplemented for compressed
// chunks (record with the default, no compression).
absl::StatusOr<std::vector<BagMessage>> ReadBag(const std::string& path, const std::set<std::string>& topics = {});

// The message as type M (its ROS datatype must be the message's). Errors:
// kInvalidArgument for another type or data that does not deserialize.
template <typename M>
absl::StatusOr<M> ReadAs(const BagMessage& m) {
  if (m.type != ros::message_traits::DataType<M>::value()) {
    return absl::InvalidArgumentError("bag message on " + m.topic + " is a " + m.type + ", not a " +
                                      ros::message_traits::DataType<M>::value());
  }
  M msg;
  try {
    ros::serialization::IStream stream(const_cast<uint8_t*>(m.data.data()), static_cast<uint32_t>(m.data.size()));
    ros::serialization::deserialize(stream, msg);
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError("bag message on " + m.topic + " does not deserialize: " + e.what());
  }
  return msg;
}

}  // namespace predrecon::ros_bridge
