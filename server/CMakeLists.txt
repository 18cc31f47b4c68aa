# server: predrecon-server and the hosting library the embedded client and the
# tests reuse.
add_library(predrecon_server_lib STATIC server.cc health_service.cc metrics.cc metrics_http.cc metrics_interceptor.cc
  admission.cc admission_service.cc auth.cc auth_service.cc)
target_link_libraries(predrecon_server_lib PUBLIC
  predrecon_core predrecon_spm_grpc predrecon_planner_grpc predrecon_hierarchical_planner gRPC::grpc++ gRPC::grpc++_reflection predrecon_grpc_std
  absl::strings absl::synchronization)

add_executable(predrecon-server main.cc)
# The SPM inference engine (LibTorch) only in the executable: the hosting
# library and its tests stay torch-free.
target_link_libraries(predrecon-server PRIVATE predrecon_server_lib predrecon_spm_engine predrecon_cli)
