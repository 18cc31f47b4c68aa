# tools: batch and operator tools. More land with their issues (data
# generation, training, evaluation, replanning, benchmarks, load tests).
add_executable(predrecon-probe probe_main.cc)
target_link_libraries(predrecon-probe PRIVATE predrecon_grpc_std predrecon_cli absl::strings)

# Map benchmark against OctoMap (docs/benchmarks.md).
find_package(octomap REQUIRED)
add_executable(predrecon-bench-map bench_map_main.cc)
target_include_directories(predrecon-bench-map SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(predrecon-bench-map PRIVATE predrecon_core predrecon_sim predrecon_cli ${OCTOMAP_LIBRARIES}
  absl::str_format)

# predrecon-scene: list, render and export simulator scenes; time the cameras.
add_executable(predrecon-scene scene_main.cc)
target_link_libraries(predrecon-scene PRIVATE predrecon_sim predrecon_cli absl::strings)

# ATSP solver benchmark: TSPLIB and planner-like instances against baselines.
add_executable(predrecon-bench-atsp bench_atsp_main.cc)
target_link_libraries(predrecon-bench-atsp PRIVATE predrecon_atsp predrecon_cli absl::str_format absl::strings)
