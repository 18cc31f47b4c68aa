# Tests of sim/ (tests/sim/<module>_test.cc), with predrecon_add_test from tests/CMakeLists.txt.
predrecon_add_test(sim_mesh_test mesh_test.cc predrecon_sim)
predrecon_add_test(sim_building_generator_test building_generator_test.cc predrecon_sim)
predrecon_add_test(sim_renderer_test renderer_test.cc predrecon_sim)
predrecon_add_test(sim_uav_test uav_test.cc predrecon_sim)
predrecon_add_test(sim_ground_truth_test ground_truth_test.cc predrecon_sim)
