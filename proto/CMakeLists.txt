# The predrecon.v1 API. Two libraries: the messages (no gRPC; what core and the
# algorithm libraries may use) and the service stubs (gRPC; for adapters only).
set(PREDRECON_PROTOS
  predrecon/v1/geometry.proto
  predrecon/v1/map.proto
  predrecon/v1/spm.proto
  predrecon/v1/planner.proto
  predrecon/v1/mission.proto
  predrecon/v1/offline.proto)
set(PREDRECON_SERVICE_PROTOS
  predrecon/v1/spm.proto
  predrecon/v1/planner.proto)

set(PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR})
get_target_property(GRPC_CPP_PLUGIN gRPC::grpc_cpp_plugin LOCATION)

# predrecon_generate_protos(<out-srcs-var> <out-grpc-srcs-var> <import-root> <protos> [GRPC <protos>])
function(predrecon_generate_protos SRCS GRPC_SRCS ROOT)
  cmake_parse_arguments(ARG "" "" "MESSAGES;SERVICES" ${ARGN})
  set(srcs)
  set(grpc_srcs)
  foreach(p ${ARG_MESSAGES})
    string(REGEX REPLACE "\\.proto$" "" base ${p})
    add_custom_command(
      OUTPUT ${PROTO_OUT}/${base}.pb.cc ${PROTO_OUT}/${base}.pb.h
      COMMAND protobuf::protoc --cpp_out=${PROTO_OUT} -I ${ROOT} ${ROOT}/${p}
      DEPENDS ${ROOT}/${p} protobuf::protoc
      COMMENT "protoc ${p}" VERBATIM)
    list(APPEND srcs ${PROTO_OUT}/${base}.pb.cc)
  endforeach()
  foreach(p ${ARG_SERVICES})
    string(REGEX REPLACE "\\.proto$" "" base ${p})
    add_custom_command(
      OUTPUT ${PROTO_OUT}/${base}.grpc.pb.cc ${PROTO_OUT}/${base}.grpc.pb.h
      COMMAND protobuf::protoc --grpc_out=${PROTO_OUT}
              --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} -I ${ROOT} ${ROOT}/${p}
      DEPENDS ${ROOT}/${p} protobuf::protoc gRPC::grpc_cpp_plugin
      COMMENT "grpc ${p}" VERBATIM)
    list(APPEND grpc_srcs ${PROTO_OUT}/${base}.grpc.pb.cc)
  endforeach()
  set(${SRCS} ${srcs} PARENT_SCOPE)
  set(${GRPC_SRCS} ${grpc_srcs} PARENT_SCOPE)
endfunction()

predrecon_generate_protos(msg_srcs grpc_srcs ${CMAKE_CURRENT_SOURCE_DIR}
  MESSAGES ${PREDRECON_PROTOS} SERVICES ${PREDRECON_SERVICE_PROTOS})

add_library(predrecon_proto STATIC ${msg_srcs})
target_include_directories(predrecon_proto PUBLIC ${PROTO_OUT})
target_link_libraries(predrecon_proto PUBLIC protobuf::libprotobuf)
# Generated code is not ours to warn about.
target_compile_options(predrecon_proto PRIVATE -w)

add_library(predrecon_grpc STATIC ${grpc_srcs})
target_link_libraries(predrecon_grpc PUBLIC predrecon_proto gRPC::grpc++)
target_compile_options(predrecon_grpc PRIVATE -w)

# The standard gRPC health service (our server implements it) and reflection
# client headers (protos from
# Debian's grpc-proto), so tests speak to the server as any standard tool does.
# Health is compiled here. Reflection's messages and stubs are already compiled
# into libgrpc++_reflection (registered as src/proto/grpc/...); compiling them
# again would register the same descriptors twice and abort at start-up, so
# only its headers are generated, under the same path, and the library is linked.
set(GRPC_PROTO_ROOT /usr/share/grpc-proto)
set(STD_ROOT ${CMAKE_CURRENT_BINARY_DIR}/std)
configure_file(${GRPC_PROTO_ROOT}/grpc/health/v1/health.proto
  ${STD_ROOT}/grpc/health/v1/health.proto COPYONLY)
configure_file(${GRPC_PROTO_ROOT}/grpc/reflection/v1alpha/reflection.proto
  ${STD_ROOT}/src/proto/grpc/reflection/v1alpha/reflection.proto COPYONLY)
predrecon_generate_protos(health_srcs health_grpc_srcs ${STD_ROOT}
  MESSAGES grpc/health/v1/health.proto SERVICES grpc/health/v1/health.proto)
predrecon_generate_protos(refl_srcs refl_grpc_srcs ${STD_ROOT}
  MESSAGES src/proto/grpc/reflection/v1alpha/reflection.proto
  SERVICES src/proto/grpc/reflection/v1alpha/reflection.proto)
add_custom_target(predrecon_reflection_headers DEPENDS ${refl_srcs} ${refl_grpc_srcs})
add_library(predrecon_grpc_std STATIC ${health_srcs} ${health_grpc_srcs})
add_dependencies(predrecon_grpc_std predrecon_reflection_headers)
target_include_directories(predrecon_grpc_std PUBLIC ${PROTO_OUT})
target_link_libraries(predrecon_grpc_std PUBLIC gRPC::grpc++ gRPC::grpc++_reflection protobuf::libprotobuf)
target_compile_options(predrecon_grpc_std PRIVATE -w)
