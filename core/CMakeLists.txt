# core: geometry, proto conversion, validation, map snapshots, recorded
# missions, configuration. Knows nothing of gRPC.
add_library(predrecon_core STATIC
  proto_convert.cc
  validation.cc
  snapshot_codec.cc
  mission_config.cc
  recorded_mission.cc
  camera.cc
  voxel_map.cc
  depth_integrator.cc
  esdf.cc
  file_io.cc
  reference.cc)
target_include_directories(predrecon_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_core PUBLIC
  predrecon_proto Eigen3::Eigen absl::flat_hash_map absl::synchronization absl::status absl::statusor absl::strings absl::time
  PRIVATE ZLIB::ZLIB)

# Glue for the thin gRPC adapters only (status mapping, stop conditions from a
# call); the algorithm libraries do not link it.
add_library(predrecon_core_grpc INTERFACE)
target_link_libraries(predrecon_core_grpc INTERFACE predrecon_core gRPC::grpc++)

# Command-line set-up for executables.
add_library(predrecon_cli STATIC cli.cc)
target_include_directories(predrecon_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_cli PUBLIC absl::flags absl::flags_parse absl::flags_usage absl::strings)
# --version: the project version and the commit at configure time (re-run
# cmake to refresh it: a build-time stamp would relink every tool per commit).
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE PREDRECON_GIT_REV OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
if(NOT git_rc EQUAL 0 OR PREDRECON_GIT_REV STREQUAL "")
  set(PREDRECON_GIT_REV unknown)
endif()
target_compile_definitions(predrecon_cli PRIVATE PREDRECON_VERSION="${PROJECT_VERSION}"
  PREDRECON_GIT_REV="${PREDRECON_GIT_REV}")

# Image files (PNG) through OpenCV; a library of its own so that only what
# writes images links OpenCV.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(predrecon_image_io STATIC image_io.cc)
target_include_directories(predrecon_image_io PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(predrecon_image_io SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(predrecon_image_io PUBLIC predrecon_core absl::status PRIVATE ${OpenCV_LIBS})

# Point-cloud files through PCL's I/O; a library of its own so that only what
# writes or reads files links PCL.
find_package(PCL 1.13 REQUIRED COMPONENTS common io)
add_library(predrecon_pcl_io STATIC point_cloud_io.cc)
target_link_libraries(predrecon_pcl_io PUBLIC predrecon_core PRIVATE ${PCL_LIBRARIES})
target_include_directories(predrecon_pcl_io SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(predrecon_pcl_io PRIVATE ${PCL_DEFINITIONS})

# Client channel credentials (TLS, mutual TLS, bearer tokens) and the flags
# the clients share (docs/security.md).
add_library(predrecon_channel_security STATIC grpc/channel_security.cc)
target_include_directories(predrecon_channel_security PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_channel_security PUBLIC gRPC::grpc++ absl::status absl::statusor absl::strings)
add_library(predrecon_channel_security_flags STATIC grpc/channel_security_flags.cc)
target_link_libraries(predrecon_channel_security_flags PUBLIC predrecon_channel_security absl::flags)
