# eval/recon: reconstruction quality (issue 7). Dense MVS on the CPU with the
# known poses (OpenCV StereoSGBM), Tanks-and-Temples metrics (PCL KD-tree),
# pictures. No gRPC here; the COLMAP text reader comes from client/.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree)

add_library(predrecon_recon STATIC
  cloud.cc
  dataset.cc
  metrics.cc
  mvs.cc
  orbit.cc
  plot.cc
  report_json.cc
  internal/nearest.cc)
target_include_directories(predrecon_recon PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(predrecon_recon SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS} ${PCL_INCLUDE_DIRS})
target_compile_definitions(predrecon_recon PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(predrecon_recon
  PUBLIC predrecon_core predrecon_sim predrecon_eval predrecon_client protobuf::libprotobuf Eigen3::Eigen absl::status absl::statusor absl::strings
  PRIVATE predrecon_pcl_io ${OpenCV_LIBS} ${PCL_LIBRARIES} absl::flat_hash_map Threads::Threads)
