# Tests mirror the source tree: tests/<component>/<module>_test.cc.
add_library(predrecon_test_support STATIC support/requests.cc support/child_process.cc support/http.cc support/box_world.cc)
target_link_libraries(predrecon_test_support PUBLIC predrecon_core)

# predrecon_add_test(<name> <source> <libraries...>)
function(predrecon_add_test name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} predrecon_test_support GTest::gtest GTest::gtest_main GTest::gmock)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${PREDRECON_T300})
endfunction()

predrecon_add_test(proto_convert_test core/proto_convert_test.cc predrecon_core)
predrecon_add_test(camera_test core/camera_test.cc predrecon_core)
predrecon_add_test(geometry_test core/geometry_test.cc predrecon_core)
predrecon_add_test(voxel_map_test core/voxel_map_test.cc predrecon_core)
predrecon_add_test(esdf_test core/esdf_test.cc predrecon_core)
predrecon_add_test(depth_integrator_test core/depth_integrator_test.cc predrecon_core predrecon_sim)
predrecon_add_test(point_cloud_io_test core/point_cloud_io_test.cc predrecon_pcl_io)
predrecon_add_test(validation_test core/validation_test.cc predrecon_core)
predrecon_add_test(snapshot_codec_test core/snapshot_codec_test.cc predrecon_core)
predrecon_add_test(recorded_mission_test core/recorded_mission_test.cc predrecon_core)
predrecon_add_test(mission_config_test core/mission_config_test.cc predrecon_core)
target_compile_definitions(mission_config_test PRIVATE
  PREDRECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

predrecon_add_test(server_test server/server_test.cc predrecon_server_lib predrecon_grpc_std)
# The Prometheus metrics endpoint (issue 14, item 6).
predrecon_add_test(metrics_test server/metrics_test.cc predrecon_server_lib predrecon_grpc)
# A real Prometheus (Debian's prometheus package) scrapes it; skipped without one.
add_test(NAME prometheus_scrape COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/server/prometheus_scrape_test.sh
  $<TARGET_FILE:predrecon-server> $<TARGET_FILE:predrecon-probe>)
set_tests_properties(prometheus_scrape PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${PREDRECON_T120})
# Admission control (issue 14, item 2): the controller, and a server overloaded with Plan calls.
predrecon_add_test(admission_test server/admission_test.cc predrecon_server_lib)
predrecon_add_test(admission_server_test server/admission_server_test.cc predrecon_server_lib predrecon_grpc_std)
# Mutual TLS and per-drone bearer tokens (issue 15, item 4); certificates made with openssl.
predrecon_add_test(auth_test server/auth_test.cc predrecon_server_lib predrecon_channel_security predrecon_grpc_std)
predrecon_add_test(secure_server_process_test server/secure_server_process_test.cc predrecon_channel_security
  predrecon_grpc_std predrecon_grpc)
add_dependencies(secure_server_process_test predrecon-server predrecon-replan predrecon-loadtest)
target_compile_definitions(secure_server_process_test PRIVATE
  PREDRECON_SERVER_BIN="$<TARGET_FILE:predrecon-server>" PREDRECON_REPLAN_BIN="$<TARGET_FILE:predrecon-replan>"
  PREDRECON_LOADTEST_BIN="$<TARGET_FILE:predrecon-loadtest>")
predrecon_add_test(server_process_test server/server_process_test.cc predrecon_grpc_std predrecon_grpc)
add_dependencies(server_process_test predrecon-server)
target_compile_definitions(server_process_test PRIVATE
  PREDRECON_SERVER_BIN="$<TARGET_FILE:predrecon-server>")

# `make mission`'s script against this build.
add_test(NAME mission_script_smoke COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/mission.sh ${CMAKE_BINARY_DIR})
set_tests_properties(mission_script_smoke PROPERTIES TIMEOUT ${PREDRECON_T120}
  PASS_REGULAR_EXPRESSION "stopped cleanly on SIGTERM")

add_subdirectory(sim)
add_subdirectory(planner_service)
add_subdirectory(spm_service)

# SurfacePrediction over gRPC with the real inference engine (issue 4).
predrecon_add_test(spm_server_test server/spm_server_test.cc predrecon_server_lib predrecon_spm_engine predrecon_grpc_std)

# Tests of client/ (issue 6): the mission loop, capture, COLMAP, reports.
add_subdirectory(eval)
add_subdirectory(client)

# Tests of tools/ (issue 7): reconstruction metrics and the CPU MVS.
add_subdirectory(tools)
add_subdirectory(ros_bridge)

# With predrecon-fly built, `make mission`'s script flies; the smoke test asks
# for a short, low-resolution box-house mission (scripts/mission.sh).
set_tests_properties(mission_script_smoke PROPERTIES ENVIRONMENT "PREDRECON_MISSION_SMOKE=1" TIMEOUT ${PREDRECON_T300}
  PASS_REGULAR_EXPRESSION "\\[mission\\] outputs: ")

# Issue 16, items 4-6: the Python client, the command-line conventions, COLMAP.
# small_mission: a short box-house flight (images, COLMAP model, recording)
# that plan_example and colmap_triangulation use.
set(SMALL_MISSION_DIR ${CMAKE_BINARY_DIR}/tests/small_mission)
add_test(NAME small_mission COMMAND predrecon-fly --scene=box_house --max_flight_time_s=20
  --image_width=640 --image_height=360 --capture_period_s=1.0 --coverage_density=4 --pictures=false
  --prediction_every=0 --progress_period_s=0 --out=${SMALL_MISSION_DIR})
set_tests_properties(small_mission PROPERTIES FIXTURES_SETUP small_mission TIMEOUT ${PREDRECON_T300}
  ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE" WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})

# The Python client's example against predrecon-server (docs/python.md). Debian's
# python3 first: python3-grpcio and python3-protobuf install for it, not for a
# python3 earlier on PATH (pyenv, a virtualenv).
find_program(PREDRECON_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(PREDRECON_PYTHON3 python3)
add_test(NAME plan_example COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/python/plan_example_test.sh
  $<TARGET_FILE:predrecon-server> ${PREDRECON_PYTHON3} ${CMAKE_BINARY_DIR}/python
  ${SMALL_MISSION_DIR}/mission.prmission)
set_tests_properties(plan_example PROPERTIES FIXTURES_REQUIRED small_mission SKIP_RETURN_CODE 77 TIMEOUT ${PREDRECON_T120})
# The Python recorded-mission reader on its own files and on predrecon-fly's.
add_test(NAME python_recorded_mission COMMAND ${PREDRECON_PYTHON3}
  ${CMAKE_CURRENT_SOURCE_DIR}/python/recorded_mission_test.py ${CMAKE_BINARY_DIR}/python
  ${SMALL_MISSION_DIR}/mission.prmission)
set_tests_properties(python_recorded_mission PROPERTIES FIXTURES_REQUIRED small_mission SKIP_RETURN_CODE 77
  TIMEOUT ${PREDRECON_T60})
# Temporal stability of the prediction over a recording (python/predrecon/prediction_stability.py).
add_test(NAME python_prediction_stability COMMAND ${PREDRECON_PYTHON3}
  ${CMAKE_CURRENT_SOURCE_DIR}/python/prediction_stability_test.py ${CMAKE_BINARY_DIR}/python
  ${SMALL_MISSION_DIR}/mission.prmission)
set_tests_properties(python_prediction_stability PROPERTIES FIXTURES_REQUIRED small_mission SKIP_RETURN_CODE 77
  TIMEOUT ${PREDRECON_T60})

# --help, --version and a bad flag on every predrecon-* executable (README.md).
set(cli_files)
foreach(t ${PREDRECON_EXECUTABLES})
  list(APPEND cli_files $<TARGET_FILE:${t}>)
endforeach()
add_test(NAME cli_conventions COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_conventions_test.sh
  ${PROJECT_VERSION} ${CMAKE_BINARY_DIR}/bin ${cli_files})
set_tests_properties(cli_conventions PROPERTIES TIMEOUT ${PREDRECON_T300})

# COLMAP's point_triangulator on the small mission's model: every image registers.
# At least 20 triangulated observations per image: a wrong pose convention
# triangulates next to nothing; the take-off image, low and at the edge of the
# others' overlap, had 29 on d85fc3c (median 173, 0.47 px), so 30 was a
# margin of one.
add_test(NAME colmap_triangulation COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/client/colmap_triangulation_test.sh
  ${PROJECT_SOURCE_DIR} ${SMALL_MISSION_DIR} ${CMAKE_BINARY_DIR}/tests/small_mission_colmap 20)
set_tests_properties(colmap_triangulation PROPERTIES FIXTURES_REQUIRED small_mission SKIP_RETURN_CODE 77
  TIMEOUT ${PREDRECON_T300})

# Issue 14, item 4: two planner replicas and the SPM behind HAProxy with drone
# affinity (deploy/haproxy/predrecon.cfg), against round robin; skips without haproxy.
add_test(NAME planner_affinity COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy/planner_affinity_test.sh
  ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR}/bin ${SMALL_MISSION_DIR}/mission.prmission)
set_tests_properties(planner_affinity PROPERTIES FIXTURES_REQUIRED small_mission SKIP_RETURN_CODE 77
  TIMEOUT ${PREDRECON_T300})
# deploy/kubernetes/predrecon.yaml checked offline (no cluster here); skips without PyYAML.
add_test(NAME kubernetes_manifest COMMAND ${PREDRECON_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/deploy/kubernetes_manifest_test.py
  ${PROJECT_SOURCE_DIR}/deploy/kubernetes/predrecon.yaml $<TARGET_FILE:predrecon-server>)
set_tests_properties(kubernetes_manifest PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${PREDRECON_T60})
