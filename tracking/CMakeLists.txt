# Per-stream pose tracking: the motion model whose prediction a tracked frame is solved from.
add_library(neuropose_tracking pose_tracker.cc)
target_link_libraries(neuropose_tracking PUBLIC neuropose_geometry absl::base absl::status PRIVATE absl::strings)
