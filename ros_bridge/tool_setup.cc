#include "ros_bridge/tool_setup.h"

#include <iostream>
#include <vector>

#include <ros/ros.h>

#include "absl/flags/flag.h"
#include "core/cli.h"

ABSL_FLAG(bool, print_params, false, "print the ROS parameters (~name) and topics of this node, then exit");

namespace predrecon::ros_bridge {

int InitNode(int argc, char** argv, const char* usage, const char* params, const char* main_file,
             const char* node_name) {
  std::vector<char*> ros_args = ParseCommandLine(argc, argv, usage, main_file);
  if (absl::GetFlag(FLAGS_print_params)) {
    std::cout << params << "\n";
    return 0;
  }
  int ros_argc = static_cast<int>(ros_args.size());
  ros::init(ros_argc, ros_args.data(), node_name);
  return -1;
}

absl::StatusOr<std::unique_ptr<spm::InferenceEngine>> EmbeddedSpm(const std::string& weights) {
  spm::InferenceEngineOptions options;
  options.weights_path = weights;
  options.max_batch = 1;  // one drone per process
  options.batch_window_ms = 0.0;
  return spm::CreateInferenceEngine(options);
}

}  // namespace predrecon::ros_bridge
