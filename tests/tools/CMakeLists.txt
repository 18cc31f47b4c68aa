# Tests of tools/ (tests/tools/<module>_test.cc), with predrecon_add_test from tests/CMakeLists.txt.
# predrecon-eval-recon end to end: a clear error for a missing dataset, and a
# small ideal orbit of box_house scored (160 x 120, 2 x 12 views).
add_test(NAME eval_recon_missing_dataset
  COMMAND predrecon-eval-recon --dataset=${CMAKE_BINARY_DIR}/no_such_dataset --scene=box_house
          --out=${CMAKE_BINARY_DIR}/eval_recon_missing)
set_tests_properties(eval_recon_missing_dataset PROPERTIES TIMEOUT ${PREDRECON_T60}
  PASS_REGULAR_EXPRESSION "NOT_FOUND: no dataset folder")
add_test(NAME eval_recon_orbit_smoke
  COMMAND predrecon-eval-recon --orbit --scene=box_house --orbit_width=160 --orbit_height=120 --orbit_views=12
          --threads=2 --dataset=${CMAKE_BINARY_DIR}/eval_recon_orbit --out=${CMAKE_BINARY_DIR}/eval_recon_orbit/recon)
set_tests_properties(eval_recon_orbit_smoke PROPERTIES TIMEOUT ${PREDRECON_T120}
  PASS_REGULAR_EXPRESSION "precision [0-9.]+ %  recall [0-9.]+ %  F-score [0-9.]+ %")

# predrecon-loadtest (issue 14): the workload and report, the runner against a
# fake server, and the tool as a process against a real predrecon-server.
predrecon_add_test(loadtest_test loadtest_test.cc predrecon_loadtest)
predrecon_add_test(loadtest_runner_test loadtest_runner_test.cc predrecon_loadtest_runner predrecon_grpc)
predrecon_add_test(loadtest_process_test loadtest_process_test.cc predrecon_loadtest)
add_dependencies(loadtest_process_test predrecon-server predrecon-loadtest)
target_compile_definitions(loadtest_process_test PRIVATE
  PREDRECON_SERVER_BIN="$<TARGET_FILE:predrecon-server>"
  PREDRECON_LOADTEST_BIN="$<TARGET_FILE:predrecon-loadtest>"
  PREDRECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# predrecon-fleet (issue 14, item 3): three box-house missions at once against
# one predrecon-server the tool starts on loopback.
add_test(NAME fleet_three_drones COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.sh ${CMAKE_BINARY_DIR}/bin
  "${PREDRECON_SANITIZE}")
set_tests_properties(fleet_three_drones PROPERTIES TIMEOUT ${PREDRECON_T300})
