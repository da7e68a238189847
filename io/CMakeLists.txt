add_library(neuropose_io json_numbers.cc line_reader.cc output_file.cc text_file.cc)
target_link_libraries(neuropose_io
  PUBLIC neuropose_build_flags Eigen3::Eigen nlohmann_json::nlohmann_json absl::statusor
  PRIVATE absl::strings)
