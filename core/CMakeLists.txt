# core: geometry, proto conversion, validation, map snapshots, recorded
# missions, configuration. Knows nothing of gRPC.
add_library(predrecon_core STATIC
  proto_convert.cc
  validation.cc
  snapshot_codec.cc
  mission_config.cc
  recorded_mission.cc
  camera.cc)
target_include_directories(predrecon_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_core PUBLIC
  predrecon_proto Eigen3::Eigen absl::status absl::statusor absl::strings absl::time
  PRIVATE ZLIB::ZLIB)

# Glue for the thin gRPC adapters only (status mapping, stop conditions from a
# call); the algorithm libraries do not link it.
add_library(predrecon_core_grpc INTERFACE)
target_link_libraries(predrecon_core_grpc INTERFACE predrecon_core gRPC::grpc++)

# Command-line set-up for executables.
add_library(predrecon_cli STATIC cli.cc)
target_include_directories(predrecon_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon_cli PUBLIC absl::flags absl::flags_parse absl::flags_usage absl::strings)
