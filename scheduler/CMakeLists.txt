add_library(neuropose_scheduler access_queue.cc)
target_link_libraries(neuropose_scheduler
  PUBLIC neuropose_build_flags absl::statusor absl::time
  PRIVATE absl::strings)
