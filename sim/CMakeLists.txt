# The event-camera simulator: meshes, trajectories, rendering, the contrast-threshold event
# model and ground truth.
add_library(neuropose_sim
  triangle_mesh.cc
  pose_trajectory.cc
  scene_files.cc
  renderer.cc
  contrast_event_model.cc
  event_simulator.cc
  default_scene.cc
  random_trajectory.cc
  object_catalog.cc)
target_link_libraries(neuropose_sim
  PUBLIC neuropose_build_flags neuropose_geometry neuropose_events Eigen3::Eigen
    nlohmann_json::nlohmann_json absl::status absl::statusor opencv_core
  PRIVATE neuropose_io absl::strings opencv_calib3d opencv_imgproc)
# Where the reference data lives beside the source tree ($NEUROPOSE_SHARED_DATA overrides it).
target_compile_definitions(neuropose_sim PRIVATE
  NEUROPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
