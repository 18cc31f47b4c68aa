# Tests of client/ (tests/client/<module>_test.cc), with predrecon_add_test from tests/CMakeLists.txt.
predrecon_add_test(client_colmap_test colmap_test.cc predrecon_client)
predrecon_add_test(client_trajectory_follower_test trajectory_follower_test.cc predrecon_client)
predrecon_add_test(client_report_test report_test.cc predrecon_client)
predrecon_add_test(client_mission_test mission_test.cc predrecon_client)
# The SPM in its own process, killed and started again (issue 15, item 3).
add_dependencies(client_mission_test predrecon-server)
target_compile_definitions(client_mission_test PRIVATE PREDRECON_SERVER_BIN="$<TARGET_FILE:predrecon-server>"
  PREDRECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
predrecon_add_test(client_safety_monitor_test safety_monitor_test.cc predrecon_client)
predrecon_add_test(client_offline_plan_test offline_plan_test.cc predrecon_client)
predrecon_add_test(client_path_shape_test path_shape_test.cc predrecon_client)
# The dataset's files survive a full disk (issue 15, item 3); reads the PNGs back with OpenCV.
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
predrecon_add_test(client_dataset_test dataset_test.cc predrecon_client ${OpenCV_LIBS})
# predrecon-fly killed with SIGKILL mid-mission and resumed (issue 15, item 3).
add_test(NAME client_resume COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh $<TARGET_FILE:predrecon-fly>
  ${CMAKE_BINARY_DIR}/tests)
set_tests_properties(client_resume PROPERTIES TIMEOUT ${PREDRECON_T300} ENVIRONMENT "OMP_WAIT_POLICY=PASSIVE"
  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
