# predrecon-loadtest (issue 14): N virtual drones replay recorded missions
# against a server. predrecon_loadtest is the workload and the report (no
# gRPC); predrecon_loadtest_runner sends over gRPC; main.cc turns flags into
# options.
add_library(predrecon_loadtest STATIC workload.cc report.cc)
target_include_directories(predrecon_loadtest PUBLIC ${PROJECT_SOURCE_DIR})
# client/report.h: JsonWriter and Percentile; tools/recon/plot.h: the PNG plot.
target_link_libraries(predrecon_loadtest PUBLIC predrecon_core absl::status absl::statusor
  PRIVATE predrecon_client predrecon_recon absl::strings absl::str_format)

add_library(predrecon_loadtest_runner STATIC runner.cc)
target_link_libraries(predrecon_loadtest_runner PUBLIC predrecon_loadtest PRIVATE predrecon_client gRPC::grpc++
  Threads::Threads)

find_package(Git QUIET)
set(PREDRECON_LOADTEST_GIT_REV unknown)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    OUTPUT_VARIABLE PREDRECON_LOADTEST_GIT_REV OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
add_executable(predrecon-loadtest main.cc)
target_compile_definitions(predrecon-loadtest PRIVATE PREDRECON_LOADTEST_GIT_REV="${PREDRECON_LOADTEST_GIT_REV}")
target_link_libraries(predrecon-loadtest PRIVATE predrecon_loadtest_runner predrecon_cli absl::strings
  absl::str_format)
