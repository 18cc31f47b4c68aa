# planner_service: the hierarchical planner. predrecon_planner is the
# algorithm side (no gRPC); predrecon_planner_grpc is the thin Planner adapter.
# GHPR (ghpr.cc) takes its convex hulls from qhull's reentrant C library
# (Debian: libqhull-dev, listed in scripts/install_deps.sh).
find_path(QHULL_R_INCLUDE_DIR libqhull_r/qhull_ra.h REQUIRED)
find_library(QHULL_R_LIBRARY NAMES qhull_r REQUIRED)

add_library(predrecon_planner STATIC planner.cc internal/parallel_for.cc astar.cc uncovered.cc clustering.cc viewpoints.cc global_tour.cc local_planner.cc ghpr.cc internal_space.cc drone_cache.cc)
target_link_libraries(predrecon_planner PUBLIC predrecon_core predrecon_atsp PRIVATE ${QHULL_R_LIBRARY})
target_include_directories(predrecon_planner PRIVATE ${QHULL_R_INCLUDE_DIR})

add_library(predrecon_planner_grpc STATIC planner_grpc_service.cc)
target_link_libraries(predrecon_planner_grpc PUBLIC predrecon_planner predrecon_grpc predrecon_core_grpc)
# (the hierarchical planner is linked by the server, below)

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

# The trajectory stage (planner_service/trajectory/): uniform B-splines, their
# optimisation (own L-BFGS) and validation against the map. No gRPC.
add_library(predrecon_trajectory STATIC
  trajectory/bspline.cc
  trajectory/optimizer.cc
  trajectory/internal/lbfgs.cc)
target_link_libraries(predrecon_trajectory PUBLIC
  predrecon_planner predrecon_core Eigen3::Eigen absl::status absl::statusor absl::strings absl::str_format absl::time)

# The whole hierarchical planner (all stages above) behind the Planner interface.
add_library(predrecon_hierarchical_planner STATIC hierarchical_planner.cc)
target_link_libraries(predrecon_hierarchical_planner PUBLIC predrecon_planner predrecon_trajectory predrecon_offline)

# Offline coverage planning with full knowledge (issue 17, docs/offline.md). No gRPC.
add_library(predrecon_offline STATIC offline_planner.cc)
target_link_libraries(predrecon_offline PUBLIC predrecon_planner predrecon_core absl::flat_hash_set absl::str_format)
