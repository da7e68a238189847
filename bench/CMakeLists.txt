add_executable(neuropnp_bench neuropnp_bench.cc)
target_link_libraries(neuropnp_bench PRIVATE neuropose_backends neuropose_eval benchmark::benchmark)

# Not a Google Benchmark: it reports percentiles and ratios across runs of different shapes.
add_executable(service_bench service_bench.cc)
target_link_libraries(service_bench PRIVATE neuropose_server neuropose_wire neuropose_eval absl::strings)

# Both find the reference data as everything else does (objects::SharedDataDirectory).
add_executable(events_bench events_bench.cc)
target_link_libraries(events_bench PRIVATE neuropose_events neuropose_objects benchmark::benchmark)

add_executable(sim_bench sim_bench.cc)
target_link_libraries(sim_bench PRIVATE neuropose_sim benchmark::benchmark)

add_executable(spose_bench spose_bench.cc)
target_link_libraries(spose_bench PRIVATE neuropose_spose_backends neuropose_sim absl::strings
  benchmark::benchmark)
target_compile_definitions(spose_bench PRIVATE NEUROPOSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")

# Not a Google Benchmark: hostile event streams against a running neuroposed (issue 19's
# targets: the daemon's CPU for a time jump, its RSS under tiny chunks, health meanwhile).
add_executable(stream_attacks stream_attacks.cc)
target_link_libraries(stream_attacks PRIVATE neuropose_proto gRPC::grpc++)

# Not a Google Benchmark: 30 minutes of mixed load with the daemons' resources sampled each
# second (bench/soak.sh runs it behind deploy/local/cluster.sh and kills replicas mid-run).
add_executable(soak_load soak_load.cc)
target_link_libraries(soak_load PRIVATE neuropose_proto neuropose_wire neuropose_eval neuropose_sim
  neuropose_events gRPC::grpc++ absl::flags absl::flags_parse absl::strings)

# Not a Google Benchmark: the C++ client library's unary latency, beside the Python client's
# (bench/client_bench.py).
add_executable(client_latency client_latency.cc)
target_link_libraries(client_latency PRIVATE neuropose_client)

# Not a Google Benchmark: tracked against independent solves over whole sequences (issue 16).
add_executable(tracking_bench tracking_bench.cc)
target_link_libraries(tracking_bench PRIVATE neuropose_backends neuropose_eval neuropose_tracking)
