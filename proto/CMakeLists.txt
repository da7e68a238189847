# C++ for the wire API (neuropose/v1) and for the grpc.health.v1 client (from Debian's
# grpc-proto), generated with an explicit protoc rule (DESIGN §5).
set(NEUROPOSE_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(GRPC_PROTO_DIR /usr/share/grpc-proto CACHE PATH "Debian grpc-proto's .proto files")

# neuropose_generate(<proto root> <path below it, without .proto>) appends to NEUROPOSE_GENERATED.
function(neuropose_generate root stem)
  set(outputs
    ${NEUROPOSE_GENERATED_DIR}/${stem}.pb.cc ${NEUROPOSE_GENERATED_DIR}/${stem}.pb.h
    ${NEUROPOSE_GENERATED_DIR}/${stem}.grpc.pb.cc ${NEUROPOSE_GENERATED_DIR}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${NEUROPOSE_GENERATED_DIR}
    COMMAND protobuf::protoc
      --proto_path=${root}
      --cpp_out=${NEUROPOSE_GENERATED_DIR}
      --grpc_out=${NEUROPOSE_GENERATED_DIR}
      --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
      ${root}/${stem}.proto
    DEPENDS ${root}/${stem}.proto
    COMMENT "Generating C++ for ${stem}.proto")
  set(NEUROPOSE_GENERATED ${NEUROPOSE_GENERATED} ${outputs} PARENT_SCOPE)
endfunction()

neuropose_generate(${CMAKE_CURRENT_SOURCE_DIR} neuropose/v1/pose_service)
neuropose_generate(${GRPC_PROTO_DIR} grpc/health/v1/health)

# Generated code is not ours to hold to our warnings: SYSTEM include, no project flags. The
# objects are shared by the in-tree library and the client library, which carries them.
add_library(neuropose_proto_objects OBJECT ${NEUROPOSE_GENERATED})
target_include_directories(neuropose_proto_objects SYSTEM
  PUBLIC $<BUILD_INTERFACE:${NEUROPOSE_GENERATED_DIR}>)
target_link_libraries(neuropose_proto_objects PUBLIC gRPC::grpc++ protobuf::libprotobuf)
add_library(neuropose_proto STATIC)
target_link_libraries(neuropose_proto PUBLIC neuropose_proto_objects)
set(NEUROPOSE_GENERATED_DIR ${NEUROPOSE_GENERATED_DIR} PARENT_SCOPE)

# A request's checks, run by the daemon on arrival and by the client library before sending.
add_library(neuropose_request_checks OBJECT request_checks.cc)
target_link_libraries(neuropose_request_checks
  PUBLIC neuropose_build_flags neuropose_proto_objects neuropose_problem_checks)

add_library(neuropose_wire correspondences.cc)
target_link_libraries(neuropose_wire
  PUBLIC neuropose_build_flags neuropose_proto neuropose_request_checks neuropose_geometry)
