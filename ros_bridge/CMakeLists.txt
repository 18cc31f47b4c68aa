# ros_bridge: the ROS 1 bridge (issue 16). predrecon_ros: a vehicle behind ROS as a
# mission platform (ros_platform.h); predrecon-ros: the mission loop on it;
# predrecon-ros-sim: the simulator as a ROS vehicle (for the integration test
# and for trying the bridge without a drone). Built only when Debian's ROS 1
# packages are installed (scripts/install_deps.sh --with=ros).
find_package(PkgConfig)
if(PkgConfig_FOUND)
  # roscpp only: Debian's rosbag headers include a ROS 2 pluginlib and do not
  # compile, so bags are read by bag_reader.h (and written by rosbag's record).
  pkg_check_modules(ROS1 IMPORTED_TARGET roscpp)
endif()
if(NOT ROS1_FOUND)
  message(STATUS "ROS 1 (roscpp) not found: predrecon-ros is not built (scripts/install_deps.sh --with=ros)")
  set(PREDRECON_HAVE_ROS OFF PARENT_SCOPE)
  return()
endif()
set(PREDRECON_HAVE_ROS ON PARENT_SCOPE)

add_library(predrecon_ros STATIC bag_reader.cc conversions.cc ros_platform.cc)
target_include_directories(predrecon_ros PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_ros PUBLIC predrecon_client PkgConfig::ROS1 absl::statusor absl::strings)
# The executables' set-up (command line, the embedded SPM).
add_library(predrecon_ros_tool STATIC tool_setup.cc)
target_link_libraries(predrecon_ros_tool PUBLIC predrecon_ros predrecon_spm_engine predrecon_cli absl::flags)

add_executable(predrecon-ros ros_main.cc)
target_link_libraries(predrecon-ros PRIVATE predrecon_ros_tool absl::strings)

add_executable(predrecon-ros-sim sim_node_main.cc)
target_link_libraries(predrecon-ros-sim PRIVATE predrecon_ros_tool predrecon_eval absl::str_format)

add_executable(predrecon-replan-bag replan_bag_main.cc)
target_link_libraries(predrecon-replan-bag PRIVATE predrecon_ros_tool absl::flags
  absl::strings absl::str_format)
