// The metadata header every predrecon client sends with Plan and Predict:
// the request's drone_id, so that a load balancer in front of several
// planner replicas can route each drone to the same replica by a header hash
// (HAProxy: `balance hdr(x-drone-id)`, deploy/haproxy/), keeping that
// drone's map/ESDF cache warm, without parsing the protobuf body. The
// services themselves go by the body's drone_id, never by this header.
#pragma once

#include <string>

#include "core/validation.h"

namespace predrecon {

inline constexpr char kDroneIdMetadataKey[] = "x-drone-id";

// Whether `drone_id` can travel as that header's value: a valid drone_id
// (ValidateId: printable ASCII, which gRPC also asks of metadata). A request
// whose id is not is sent without the header, and validation answers it.
inline bool DroneIdFitsMetadata(const std::string& drone_id) {
  return ValidateId(drone_id, "drone_id", RequestLimits().max_id_chars, /*required=*/true).ok();
}

}  // namespace predrecon
