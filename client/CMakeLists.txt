# client: predrecon-fly, the flight client. predrecon_client holds the mission
# loop, capture, coverage, dataset and report writers (no main); the
# executable only turns flags into options.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)

add_library(predrecon_client STATIC
  colmap.cc
  dataset.cc
  mission.cc
  mission_options.cc
  mission_planning.cc
  mission_prediction.cc
  mission_report.cc
  mission_resume.cc
  motion.cc
  offline_plan.cc
  path_shape.cc
  report.cc
  safety_monitor.cc
  services.cc
  sim_platform.cc
  trajectory_follower.cc)
target_include_directories(predrecon_client PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(predrecon_client SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(predrecon_client
  PUBLIC predrecon_core predrecon_image_io predrecon_eval predrecon_sim predrecon_offline predrecon_spm predrecon_server_lib predrecon_grpc predrecon_pcl_io
         predrecon_channel_security
         absl::status absl::statusor absl::strings absl::str_format absl::time absl::flat_hash_map
  PRIVATE ${OpenCV_LIBS} gRPC::grpc++ Threads::Threads)

add_executable(predrecon-fly fly_main.cc)
target_link_libraries(predrecon-fly PRIVATE predrecon_client predrecon_spm_engine predrecon_cli predrecon_channel_security_flags absl::strings
  absl::str_format)
