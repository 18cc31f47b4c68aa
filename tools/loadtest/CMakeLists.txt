# predrecon-loadtest (issue 14): N virtual drones replay recorded missions
# against a server. predrecon_loadtest is the workload and the report (no
# gRPC); predrecon_loadtest_runner sends over gRPC; main.cc turns flags into
# options.
add_library(predrecon_loadtest STATIC workload.cc report.cc)
target_include_directories(predrecon_loadtest PUBLIC ${PROJECT_SOURCE_DIR})
# client/report.h: JsonWriter and Percentile; eval/recon/plot.h: the PNG plot.
target_link_libraries(predrecon_loadtest PUBLIC predrecon_core absl::status absl::statusor
  PRIVATE predrecon_client predrecon_recon absl::strings absl::str_format)

add_library(predrecon_loadtest_runner STATIC runner.cc)
target_link_libraries(predrecon_loadtest_runner PUBLIC predrecon_loadtest predrecon_channel_security PRIVATE predrecon_client gRPC::grpc++
  Threads::Threads)

# The commit the binary is built from, for the report (git_rev.cmake).
add_custom_target(predrecon_loadtest_git_rev
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CMAKE_CURRENT_BINARY_DIR}/git_rev.h
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_rev.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/git_rev.h VERBATIM)
add_executable(predrecon-loadtest main.cc)
add_dependencies(predrecon-loadtest predrecon_loadtest_git_rev)
target_include_directories(predrecon-loadtest PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(predrecon-loadtest PRIVATE predrecon_loadtest_runner predrecon_cli predrecon_channel_security_flags absl::strings
  absl::str_format)
