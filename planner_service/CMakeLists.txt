# planner_service: the hierarchical planner. predrecon_planner is the
# algorithm side (no gRPC); predrecon_planner_grpc is the thin Planner adapter.
add_library(predrecon_planner STATIC planner.cc)
target_link_libraries(predrecon_planner PUBLIC predrecon_core)

add_library(predrecon_planner_grpc STATIC planner_grpc_service.cc)
target_link_libraries(predrecon_planner_grpc PUBLIC predrecon_planner predrecon_grpc predrecon_core_grpc)
