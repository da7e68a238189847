add_library(neuropose_neuropnp network.cc sampling.cc solver.cc topology.cc)
target_link_libraries(neuropose_neuropnp PUBLIC neuropose_geometry absl::status absl::statusor absl::strings absl::time)
