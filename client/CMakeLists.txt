# libneuropose-client: the C++ library that robot programs link (include/neuropose/client.h).
# One static archive that carries what it needs of the tree (the wire messages' generated code
# and the request checks), so that an installed copy depends on Debian packages only: gRPC,
# protobuf, Abseil and Eigen.
add_library(neuropose_client STATIC client.cc pose_stream.cc conversions.cc
  $<TARGET_OBJECTS:neuropose_proto_objects>
  $<TARGET_OBJECTS:neuropose_request_checks>
  $<TARGET_OBJECTS:neuropose_problem_checks>)
add_library(neuropose::client ALIAS neuropose_client)
set_target_properties(neuropose_client PROPERTIES OUTPUT_NAME neuropose-client EXPORT_NAME client)
target_include_directories(neuropose_client
  PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${NEUROPOSE_VERSION_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(neuropose_client SYSTEM PUBLIC $<BUILD_INTERFACE:${NEUROPOSE_GENERATED_DIR}>)
target_link_libraries(neuropose_client
  PUBLIC gRPC::grpc++ protobuf::libprotobuf absl::status absl::statusor Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:neuropose_build_flags> absl::strings)
