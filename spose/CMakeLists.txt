# SPose described once: the network, SimCC coordinates, the executor interface.
add_library(neuropose_spose network.cc simcc.cc architectures.cc model_file.cc
  input_frames.cc)
target_link_libraries(neuropose_spose
  PUBLIC neuropose_build_flags neuropose_events Eigen3::Eigen nlohmann_json::nlohmann_json
    absl::status absl::statusor
  PRIVATE absl::strings)
