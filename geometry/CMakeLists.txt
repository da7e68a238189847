add_library(neuropose_geometry
  camera.cc
  dlt.cc
  epnp_refinement.cc
  metrics.cc
  normalization.cc
  pose_recovery.cc
  problem_validation.cc
  se3.cc)
target_link_libraries(neuropose_geometry
  PUBLIC neuropose_build_flags Eigen3::Eigen absl::status absl::statusor
  PRIVATE absl::strings opencv_core opencv_calib3d)
