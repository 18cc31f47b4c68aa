# Writes git_rev.h (PREDRECON_LOADTEST_GIT_REV: the commit of HEAD) at every build, touching it only when it changes, so the
# report names the commit the binary was built from, not the one CMake was
# configured at. Run as: cmake -DSRC=<repo> -DOUT=<header> -P git_rev.cmake
set(rev unknown)
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --short HEAD WORKING_DIRECTORY ${SRC}
    OUTPUT_VARIABLE rev OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    set(rev unknown)
  endif()
endif()
set(text "#define PREDRECON_LOADTEST_GIT_REV \"${rev}\"\n")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT "${old}" STREQUAL "${text}")
  file(WRITE ${OUT} "${text}")
endif()
