# The Python client (docs/python.md): protoc's Python output and
# grpc_python_plugin's stubs for every proto of proto/predrecon/v1/, generated
# at build time into build/python/predrecon/v1/, with the hand-written modules
# of python/predrecon/ beside them and the example in build/python/examples/.
# The plugin comes with Debian's protobuf-compiler-grpc; running the client
# needs python3-grpcio and python3-protobuf (scripts/install_deps.sh).
find_program(PREDRECON_GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(NOT PREDRECON_GRPC_PYTHON_PLUGIN)
  message(STATUS "grpc_python_plugin not found (Debian: protobuf-compiler-grpc): no Python client")
  return()
endif()

set(PY_OUT ${CMAKE_BINARY_DIR}/python)
set(PROTO_ROOT ${PROJECT_SOURCE_DIR}/proto)
file(GLOB PREDRECON_PY_PROTOS CONFIGURE_DEPENDS RELATIVE ${PROTO_ROOT} ${PROTO_ROOT}/predrecon/v1/*.proto)

set(py_outputs)
foreach(p ${PREDRECON_PY_PROTOS})
  string(REGEX REPLACE "\\.proto$" "" base ${p})
  add_custom_command(
    OUTPUT ${PY_OUT}/${base}_pb2.py ${PY_OUT}/${base}_pb2_grpc.py
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PY_OUT}
    COMMAND protobuf::protoc --python_out=${PY_OUT} --grpc_python_out=${PY_OUT}
            --plugin=protoc-gen-grpc_python=${PREDRECON_GRPC_PYTHON_PLUGIN} -I ${PROTO_ROOT} ${PROTO_ROOT}/${p}
    DEPENDS ${PROTO_ROOT}/${p} protobuf::protoc
    COMMENT "protoc (Python) ${p}" VERBATIM)
  list(APPEND py_outputs ${PY_OUT}/${base}_pb2.py ${PY_OUT}/${base}_pb2_grpc.py)
endforeach()

# Packages: predrecon/__init__.py carries the version; predrecon/v1 is a plain package.
configure_file(predrecon/__init__.py.in ${PY_OUT}/predrecon/__init__.py @ONLY)
file(CONFIGURE OUTPUT ${PY_OUT}/predrecon/v1/__init__.py
  CONTENT "# The predrecon.v1 API, generated from proto/predrecon/v1 (python/CMakeLists.txt).\n")

# Hand-written modules and the example, copied so build/python is self-contained.
foreach(f predrecon/recorded_mission.py predrecon/prediction_stability.py examples/plan_example.py)
  add_custom_command(OUTPUT ${PY_OUT}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${PY_OUT}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${f} COMMENT "python/${f}" VERBATIM)
  list(APPEND py_outputs ${PY_OUT}/${f})
endforeach()

add_custom_target(predrecon_python ALL DEPENDS ${py_outputs})

# `cmake --install build [--prefix P]`: the package under P/lib/python3/dist-packages
# (on Debian's python3's path for P=/usr/local), the example under P/share/predrecon/examples.
install(DIRECTORY ${PY_OUT}/predrecon DESTINATION lib/python3/dist-packages
  FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
install(PROGRAMS ${PY_OUT}/examples/plan_example.py DESTINATION share/predrecon/examples)
