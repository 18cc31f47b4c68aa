# planner_service: the hierarchical planner. predrecon_planner is the
# algorithm side (no gRPC); predrecon_planner_grpc is the thin Planner adapter.
add_library(predrecon_planner STATIC planner.cc astar.cc uncovered.cc clustering.cc viewpoints.cc global_tour.cc local_planner.cc hierarchical_planner.cc internal_space.cc)
target_link_libraries(predrecon_planner PUBLIC predrecon_core predrecon_atsp)

add_library(predrecon_planner_grpc STATIC planner_grpc_service.cc)
target_link_libraries(predrecon_planner_grpc PUBLIC predrecon_planner predrecon_grpc predrecon_core_grpc)

# The ATSP solver of the global tour and its TSPLIB reader (planner_service/tsp/).
# No gRPC, no Torch.
add_library(predrecon_atsp STATIC
  tsp/atsp.cc
  tsp/tsplib.cc
  tsp/internal/construction.cc
  tsp/internal/held_karp.cc
  tsp/internal/instances.cc
  tsp/internal/local_search.cc)
target_link_libraries(predrecon_atsp PUBLIC
  predrecon_core Eigen3::Eigen absl::span absl::status absl::statusor absl::strings absl::time)
