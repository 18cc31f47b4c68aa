// Set-up shared by the ros_bridge executables: the command line of a ROS
// node, and the SPM embedded in the process.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "spm_service/inference_engine.h"

namespace predrecon::ros_bridge {

// --help, --version and --print_params (which prints `params`) are ours, the
// rest (_param:=value, __name:=...) is ROS's: parses the command line
// (core/cli.h; `main_file` names the file of the node's flags) and, unless it
// was one of ours, calls ros::init as `node_name`. Returns the exit status
// when the program is done (after --help, --version or --print_params), -1
// when the node goes on.
int InitNode(int argc, char** argv, const char* usage, const char* params, const char* main_file,
             const char* node_name);

// The SPM's inference engine over `weights` for one drone (no batching
// window), to embed in the process.
absl::StatusOr<std::unique_ptr<spm::InferenceEngine>> EmbeddedSpm(const std::string& weights);

}  // namespace predrecon::ros_bridge
