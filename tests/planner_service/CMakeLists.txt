# Tests of planner_service/ (tests/planner_service/<module>_test.cc), with
# predrecon_add_test from tests/CMakeLists.txt.

# The TSPLIB instances live beside the repository, in shared/data/tsplib; the
# tests that need them skip when it is absent.
set(PREDRECON_TSPLIB_DIR "${PROJECT_SOURCE_DIR}/../shared/data/tsplib")

predrecon_add_test(atsp_test atsp_test.cc predrecon_atsp)
target_compile_definitions(atsp_test PRIVATE PREDRECON_TSPLIB_DIR="${PREDRECON_TSPLIB_DIR}")

predrecon_add_test(tsplib_test tsplib_test.cc predrecon_atsp)
target_compile_definitions(tsplib_test PRIVATE PREDRECON_TSPLIB_DIR="${PREDRECON_TSPLIB_DIR}")
predrecon_add_test(astar_test astar_test.cc predrecon_planner)
predrecon_add_test(uncovered_test uncovered_test.cc predrecon_planner)
predrecon_add_test(clustering_test clustering_test.cc predrecon_planner)
predrecon_add_test(viewpoints_test viewpoints_test.cc predrecon_planner)
predrecon_add_test(global_tour_test global_tour_test.cc predrecon_planner)
predrecon_add_test(local_planner_test local_planner_test.cc predrecon_planner)
predrecon_add_test(trajectory_test trajectory_test.cc predrecon_trajectory)
predrecon_add_test(hierarchical_planner_test hierarchical_planner_test.cc predrecon_hierarchical_planner predrecon_sim)
predrecon_add_test(internal_space_test internal_space_test.cc predrecon_planner)
predrecon_add_test(drone_cache_test drone_cache_test.cc predrecon_planner predrecon_sim)
predrecon_add_test(parallel_for_test parallel_for_test.cc predrecon_planner)
predrecon_add_test(offline_planner_test offline_planner_test.cc predrecon_offline)
