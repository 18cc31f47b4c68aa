// The metadata header every predrecon client sends with Plan and Predict:
// the request's drone_id, so that a load balancer in front of several
// planner replicas can route each drone to the same replica by a header hash
// (HAProxy: `balance hdr(x-drone-id)`, deploy/haproxy/), keeping that
// drone's map/ESDF cache warm, without parsing the protobuf body. The
// services themselves go by the body's drone_id, never by this header.
#pragma once

#include <string>

namespace predrecon {

inline constexpr char kDroneIdMetadataKey[] = "x-drone-id";

// Whether `drone_id` can travel as that header's value: not empty, printable
// ASCII (what validation asks of a drone_id; gRPC refuses other bytes in
// metadata). A request whose id cannot is sent without the header, and
// validation answers it.
inline bool DroneIdFitsMetadata(const std::string& drone_id) {
  if (drone_id.empty() || drone_id.size() > 128) return false;
  for (char c : drone_id) {
    if (c < 0x20 || c > 0x7e) return false;
  }
  return true;
}

}  // namespace predrecon
