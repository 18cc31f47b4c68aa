# Tests of client/ (tests/client/<module>_test.cc), with predrecon_add_test from tests/CMakeLists.txt.
predrecon_add_test(client_colmap_test colmap_test.cc predrecon_client)
predrecon_add_test(client_trajectory_follower_test trajectory_follower_test.cc predrecon_client)
predrecon_add_test(client_report_test report_test.cc predrecon_client)
predrecon_add_test(client_mission_test mission_test.cc predrecon_client)
predrecon_add_test(client_safety_monitor_test safety_monitor_test.cc predrecon_client)
predrecon_add_test(client_offline_plan_test offline_plan_test.cc predrecon_client)
# The dataset's files survive a full disk (issue 15, item 3); reads the PNGs back with OpenCV.
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
predrecon_add_test(client_dataset_test dataset_test.cc predrecon_client ${OpenCV_LIBS})
