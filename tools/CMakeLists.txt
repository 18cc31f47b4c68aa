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

# SPM: parameters, FLOPs and CPU latency of the networks (issue 4).
add_executable(predrecon-bench-spm spm_bench_main.cc)
target_link_libraries(predrecon-bench-spm PRIVATE predrecon_spm_net predrecon_cli absl::strings)

# SPM training data from procedural buildings (issue 4).
add_executable(predrecon-spm-data spm_data_main.cc)
target_link_libraries(predrecon-spm-data PRIVATE predrecon_spm_data predrecon_sim predrecon_pcl_io predrecon_core
  predrecon_cli absl::strings absl::str_format)

# SPM training (issue 4).
add_executable(predrecon-train-spm spm_train_main.cc)
target_link_libraries(predrecon-train-spm PRIVATE predrecon_spm_net predrecon_spm_data predrecon_cli absl::strings
  absl::str_format)

# predrecon-bench-spm --mode=engine: the inference engine's latency and batching throughput (issue 4).
target_link_libraries(predrecon-bench-spm PRIVATE predrecon_spm_engine absl::str_format absl::synchronization)

# SPM evaluation against PCN and geometric baselines, with pictures (issue 4).
add_executable(predrecon-eval-spm spm_eval_main.cc)
target_link_libraries(predrecon-eval-spm PRIVATE predrecon_spm_net predrecon_spm_data predrecon_spm_baselines predrecon_spm_metrics
  predrecon_sim predrecon_pcl_io predrecon_cli absl::strings absl::str_format)

# Offline replanning of recorded missions (issue 6; the planner benchmark's input, issue 5).
add_executable(predrecon-replan replan_main.cc)
target_link_libraries(predrecon-replan PRIVATE predrecon_client predrecon_core predrecon_cli predrecon_channel_security_flags absl::strings
  absl::str_format)

# Planner latency per stage, with and without the per-drone cache (issue 5; docs/benchmarks.md).
add_executable(predrecon-bench-planner bench_planner_main.cc)
target_link_libraries(predrecon-bench-planner PRIVATE predrecon_hierarchical_planner predrecon_sim predrecon_core
  predrecon_cli absl::str_format)

# Reconstruction quality: CPU MVS and Tanks-and-Temples scores (issue 7).
add_executable(predrecon-eval-recon eval_recon_main.cc)
target_link_libraries(predrecon-eval-recon PRIVATE predrecon_recon predrecon_sim predrecon_cli absl::strings
  absl::str_format)
add_executable(predrecon-bench-missions bench_missions_main.cc)
target_link_libraries(predrecon-bench-missions PRIVATE predrecon_recon predrecon_cli absl::strings absl::str_format)

# Offline coverage planning with full knowledge: re-flights and the benchmark's yardstick (issue 17, docs/offline.md).
add_executable(predrecon-plan-offline plan_offline_main.cc)
target_link_libraries(predrecon-plan-offline PRIVATE predrecon_client predrecon_cli absl::strings absl::str_format)

# Load tests of a running server: N virtual drones replay recorded missions (issue 14, docs/loadtest.md).
add_subdirectory(loadtest)
add_subdirectory(fleet)
