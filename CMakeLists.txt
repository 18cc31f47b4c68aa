# predrecon: planning drone flights for 3D reconstruction (after PredRecon).
# Layout and dependency direction: ../shared/design/ARCHITECTURE.md and README.md.
cmake_minimum_required(VERSION 3.22)
# C is enabled because PCL's VTK needs it.
project(predrecon VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

option(PREDRECON_FUZZ "Build the libFuzzer targets of fuzz/ (clang; scripts/fuzz.sh)" OFF)

# Sanitizer builds (`make test-asan`: address,undefined into build-asan/;
# `make test-tsan`: thread into build-tsan/; docs/reliability.md). Tests run
# slower under them: their ctest timeouts are multiplied by
# PREDRECON_TIMEOUT_SCALE (PREDRECON_T60/T120/T300/T600 below).
set(PREDRECON_SANITIZE "" CACHE STRING "Sanitizers to build with: address,undefined or thread (empty: none)")
if(PREDRECON_SANITIZE)
  add_compile_options(-fsanitize=${PREDRECON_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${PREDRECON_SANITIZE})
  add_compile_definitions(PREDRECON_SANITIZER_BUILD=1)
  if(PREDRECON_SANITIZE MATCHES "thread")
    # Debian's Abseil is not built with TSan: its synchronisation entry points
    # are wrapped and annotated for TSan in every target (core/tsan_absl_sync.cc).
    add_library(predrecon_tsan_absl_sync INTERFACE)
    target_sources(predrecon_tsan_absl_sync INTERFACE ${PROJECT_SOURCE_DIR}/core/tsan_absl_sync.cc)
    foreach(symbol
        _ZN4absl7debian35Mutex4LockEv _ZN4absl7debian35Mutex6UnlockEv _ZN4absl7debian35Mutex10ReaderLockEv
        _ZN4absl7debian35Mutex12ReaderUnlockEv _ZN4absl7debian35Mutex5AwaitERKNS0_9ConditionE
        _ZN4absl7debian35Mutex17AwaitWithDeadlineERKNS0_9ConditionENS0_4TimeE
        _ZN4absl7debian37CondVar15WaitWithTimeoutEPNS0_5MutexENS0_8DurationE _ZN4absl7debian37CondVar4WaitEPNS0_5MutexE
        _ZN4absl7debian37CondVar16WaitWithDeadlineEPNS0_5MutexENS0_4TimeE
        _ZN4absl7debian312Notification6NotifyEv _ZNK4absl7debian312Notification19WaitForNotificationEv
        _ZNK4absl7debian312Notification30WaitForNotificationWithTimeoutENS0_8DurationE
        _ZN4absl7debian37Barrier5BlockEv)
      target_link_options(predrecon_tsan_absl_sync INTERFACE "LINKER:--wrap=${symbol}")
    endforeach()
    target_link_libraries(predrecon_tsan_absl_sync INTERFACE absl::synchronization)
    link_libraries(predrecon_tsan_absl_sync)
  endif()
  set(PREDRECON_TIMEOUT_SCALE_DEFAULT 5)
else()
  set(PREDRECON_TIMEOUT_SCALE_DEFAULT 1)
endif()
set(PREDRECON_TIMEOUT_SCALE ${PREDRECON_TIMEOUT_SCALE_DEFAULT} CACHE STRING "Multiplier of every test's ctest timeout")
foreach(seconds 60 120 300 600)
  math(EXPR PREDRECON_T${seconds} "${seconds} * ${PREDRECON_TIMEOUT_SCALE}")
endforeach()

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Dependencies point one way: core <- sim, spm_service, planner_service <- server, client <- tools.
add_subdirectory(proto)
add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(spm_service)
add_subdirectory(planner_service)
add_subdirectory(server)
add_subdirectory(eval)
add_subdirectory(client)
add_subdirectory(tools)
add_subdirectory(ros_bridge)
# The Python client generated from proto/ (build/python/, docs/python.md).
add_subdirectory(python)

# Every predrecon-* executable of the tree, in PREDRECON_EXECUTABLES: installed
# into bin/ by `cmake --install build [--prefix P]` and checked for the
# command-line conventions by the cli_conventions test.
function(predrecon_collect_executables dir out)
  set(found ${${out}})
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t ${targets})
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "EXECUTABLE" AND t MATCHES "^predrecon-")
      list(APPEND found ${t})
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(d ${subdirs})
    predrecon_collect_executables(${d} found)
  endforeach()
  set(${out} ${found} PARENT_SCOPE)
endfunction()
set(PREDRECON_EXECUTABLES)
predrecon_collect_executables(${PROJECT_SOURCE_DIR} PREDRECON_EXECUTABLES)
if(PREDRECON_EXECUTABLES)
  install(TARGETS ${PREDRECON_EXECUTABLES} RUNTIME DESTINATION bin)
endif()

if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
# The fuzz targets (PREDRECON_FUZZ), or their seed corpora replayed as ctest tests.
if(PREDRECON_FUZZ OR BUILD_TESTING)
  add_subdirectory(fuzz)
endif()
