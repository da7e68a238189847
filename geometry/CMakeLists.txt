# The checks every problem passes (Eigen and Abseil only, no OpenCV): the client library runs
# them before sending, so they are objects that both it and the geometry library take in.
add_library(neuropose_problem_checks OBJECT problem_validation.cc gross_outliers.cc)
target_link_libraries(neuropose_problem_checks
  PUBLIC neuropose_build_flags Eigen3::Eigen absl::status absl::statusor absl::strings)

add_library(neuropose_geometry
  camera.cc
  dlt.cc
  epnp_refinement.cc
  metrics.cc
  pose_covariance.cc
  normalization.cc
  pose_recovery.cc
  se3.cc)
target_link_libraries(neuropose_geometry
  PUBLIC neuropose_build_flags neuropose_problem_checks Eigen3::Eigen absl::status absl::statusor
  PRIVATE absl::strings opencv_core opencv_calib3d)
