# Tests of ros_bridge/: predrecon-ros flying a mission through a real roscore
# and the simulator as a ROS vehicle. Skipped, saying why, without ROS 1.
if(PREDRECON_HAVE_ROS)
  add_test(NAME ros_bridge_mission
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ros_bridge_test.sh ${CMAKE_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
  set_tests_properties(ros_bridge_mission PROPERTIES TIMEOUT ${PREDRECON_T600} RUN_SERIAL TRUE)
else()
  add_test(NAME ros_bridge_mission COMMAND sh -c
    "echo 'ROS 1 is not installed: the ROS bridge is not built (bash scripts/install_deps.sh --with=ros)'; exit 77")
  set_tests_properties(ros_bridge_mission PROPERTIES SKIP_RETURN_CODE 77)
endif()
