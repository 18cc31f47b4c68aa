// Mission configuration: the paper's defaults, and loading from protobuf text
// format (*.textproto, e.g. deploy/configs/mission_default.textproto) into the
// same v1::MissionConfig the API carries.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon {

// The defaults: capture camera 1280 x 720, 80 x 60 deg, 0.25-11 m; depth
// camera 640 x 480, 60 x 46.8 deg, 0.25-11 m; v_max 0.85 m/s, omega 0.5 rad/s,
// a_max 1.0 m/s^2; safety margin 0.5 m; target bounds of the palace scene
// (15 x 25 x 14 m centred on the origin, on the ground).
v1::MissionConfig DefaultMissionConfig();

// Parses `text` (protobuf text format). Fields the text leaves out keep the
// values of `base`. INVALID_ARGUMENT with line and column on a syntax error,
// or naming the field when the result does not validate.
absl::StatusOr<v1::MissionConfig> ParseMissionConfig(const std::string& text,
                                                     const v1::MissionConfig& base = DefaultMissionConfig());

// Reads and parses a file; NOT_FOUND when it cannot be read.
absl::StatusOr<v1::MissionConfig> LoadMissionConfig(const std::string& path,
                                                    const v1::MissionConfig& base = DefaultMissionConfig());

}  // namespace predrecon
