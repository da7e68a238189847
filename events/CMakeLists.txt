add_library(neuropose_events event_decoder.cc raw_format.cc evt2_decoder.cc evt3_decoder.cc
  csv_events.cc event_encoder.cc raw_encoders.cc event_file.cc event_stack.cc)
target_link_libraries(neuropose_events
  PUBLIC neuropose_build_flags absl::status absl::statusor
  PRIVATE absl::strings)
