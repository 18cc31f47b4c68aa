# fuzz/: libFuzzer targets for every decoder and validator that takes outside
# bytes (docs/reliability.md, "Fuzzing").
#
# Two modes, the same harness sources:
#  - PREDRECON_FUZZ=ON (clang; scripts/fuzz.sh configures build-fuzz/ with
#    -fsanitize=fuzzer-no-link,address,undefined for every library): one
#    libFuzzer executable per target, fuzz_<target>.
#  - otherwise, with BUILD_TESTING (the normal gcc build): each harness with
#    replay_main.cc, a small main() that runs every file of the target's seed
#    corpus (fuzz/corpus/<target>/) and regression inputs
#    (fuzz/regressions/<target>/) through it once, as the ctest test
#    fuzz_<target>. Crashes once found stay fixed.
# Only the libraries the targets need are linked; mesh and COLMAP readers are
# compiled from their single source files so that the fuzz build does not
# build the simulator or the flight client.

set(FUZZ_DIR ${CMAKE_CURRENT_SOURCE_DIR})

if(PREDRECON_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PREDRECON_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ "
                      "-DCMAKE_C_COMPILER=clang, as scripts/fuzz.sh does")
endif()

add_custom_target(predrecon_fuzzers)

# predrecon_fuzz_target(<name> SOURCES <files> LIBS <libs> [DEFINES <definitions>]
#                       [CORPUS <name of the target whose seeds and regressions it shares>])
function(predrecon_fuzz_target name)
  cmake_parse_arguments(ARG "" "CORPUS" "SOURCES;LIBS;DEFINES" ${ARGN})
  if(NOT ARG_CORPUS)
    set(ARG_CORPUS ${name})
  elseif(NOT PREDRECON_FUZZ)
    return()  # its twin replays the same inputs through the whole path
  endif()
  if(PREDRECON_FUZZ)
    set(exe fuzz_${name})
    add_executable(${exe} ${ARG_SOURCES})
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    set(exe fuzz_${name}_replay)
    add_executable(${exe} ${ARG_SOURCES} ${FUZZ_DIR}/replay_main.cc)
    add_test(NAME fuzz_${name}
             COMMAND ${exe} ${FUZZ_DIR}/corpus/${ARG_CORPUS} ${FUZZ_DIR}/regressions/${ARG_CORPUS})
    set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT ${PREDRECON_T300})
  endif()
  target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${exe} PRIVATE ${ARG_LIBS})
  target_compile_definitions(${exe} PRIVATE PREDRECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ${ARG_DEFINES})
  add_dependencies(predrecon_fuzzers ${exe})
endfunction()

predrecon_fuzz_target(snapshot SOURCES snapshot_fuzzer.cc LIBS predrecon_core ZLIB::ZLIB)
predrecon_fuzz_target(snapshot_raw SOURCES snapshot_raw_fuzzer.cc LIBS predrecon_core)
predrecon_fuzz_target(plan_request SOURCES plan_request_fuzzer.cc
  LIBS predrecon_planner_grpc predrecon_hierarchical_planner ZLIB::ZLIB)
predrecon_fuzz_target(predict_request SOURCES predict_request_fuzzer.cc
  LIBS predrecon_spm_grpc predrecon_spm_engine)
# The same two harnesses with a planner / predictor that answers at once:
# validation, decoding and conversion only, at thousands of inputs a second.
predrecon_fuzz_target(plan_validation SOURCES plan_request_fuzzer.cc
  LIBS predrecon_planner_grpc predrecon_hierarchical_planner ZLIB::ZLIB DEFINES PREDRECON_FUZZ_VALIDATION_ONLY
  CORPUS plan_request)
predrecon_fuzz_target(predict_validation SOURCES predict_request_fuzzer.cc
  LIBS predrecon_spm_grpc predrecon_spm_engine DEFINES PREDRECON_FUZZ_VALIDATION_ONLY
  CORPUS predict_request)
predrecon_fuzz_target(recorded_mission SOURCES recorded_mission_fuzzer.cc LIBS predrecon_core)
predrecon_fuzz_target(mission_config SOURCES mission_config_fuzzer.cc LIBS predrecon_core)
predrecon_fuzz_target(mesh_obj SOURCES mesh_obj_fuzzer.cc ${PROJECT_SOURCE_DIR}/sim/mesh.cc LIBS predrecon_core)
predrecon_fuzz_target(mesh_ply SOURCES mesh_ply_fuzzer.cc ${PROJECT_SOURCE_DIR}/sim/mesh.cc LIBS predrecon_core)
predrecon_fuzz_target(point_cloud SOURCES point_cloud_fuzzer.cc LIBS predrecon_pcl_io)
predrecon_fuzz_target(tsplib SOURCES tsplib_fuzzer.cc LIBS predrecon_atsp)
predrecon_fuzz_target(colmap SOURCES colmap_fuzzer.cc ${PROJECT_SOURCE_DIR}/client/colmap.cc
  LIBS predrecon_core absl::strings absl::str_format)

# The seed corpus generator (a few small real inputs; see its header), not
# built by default: cmake --build <dir> --target predrecon-fuzz-seeds.
add_executable(predrecon-fuzz-seeds EXCLUDE_FROM_ALL make_seeds_main.cc)
target_include_directories(predrecon-fuzz-seeds PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(predrecon-fuzz-seeds PRIVATE predrecon_core predrecon_pcl_io ZLIB::ZLIB)
