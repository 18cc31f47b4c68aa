# tools: batch and operator tools. More land with their issues (data
# generation, training, evaluation, replanning, benchmarks, load tests).
add_executable(predrecon-probe probe_main.cc)
target_link_libraries(predrecon-probe PRIVATE predrecon_grpc_std predrecon_cli absl::strings)
