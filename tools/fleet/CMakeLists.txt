# predrecon-fleet (issue 14, item 3): K simulated drones against one ground
# station. A Python script (standard library only), copied to bin/ with the
# project's version and commit filled in.
find_package(Git QUIET)
set(PREDRECON_GIT_REV unknown)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    OUTPUT_VARIABLE rev OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
  if(git_rc EQUAL 0 AND NOT rev STREQUAL "")
    set(PREDRECON_GIT_REV ${rev})
  endif()
endif()
configure_file(fleet.py ${CMAKE_BINARY_DIR}/bin/predrecon-fleet @ONLY
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
install(PROGRAMS ${CMAKE_BINARY_DIR}/bin/predrecon-fleet DESTINATION bin)
