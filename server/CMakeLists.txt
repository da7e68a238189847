add_library(neuropose_server
  client_identity.cc
  stack_memory.cc
  daemon.cc
  daemon_config.cc
  event_stream.cc
  feed_threads.cc
  memory_release.cc
  pose_service.cc
  proto_convert.cc
  service_metrics.cc
  solve_jobs.cc)
target_link_libraries(neuropose_server
  PUBLIC neuropose_build_flags neuropose_scheduler neuropose_pipeline neuropose_proto neuropose_wire gRPC::grpc++
    prometheus-cpp::core prometheus-cpp::pull absl::statusor absl::time absl::synchronization
  PRIVATE gRPC::grpc++_reflection neuropose_io nlohmann_json::nlohmann_json absl::strings)

add_executable(neuroposed main.cc)
target_link_libraries(neuroposed PRIVATE neuropose_server absl::flags absl::flags_parse
  absl::flags_usage absl::flags_config)
