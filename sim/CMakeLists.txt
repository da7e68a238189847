# The event-camera simulator: trajectories, rendering, the contrast-threshold event model and
# ground truth (the meshes and cameras it renders are objects/).
add_library(neuropose_sim
  pose_trajectory.cc
  scene_files.cc
  renderer.cc
  contrast_event_model.cc
  event_simulator.cc
  default_scene.cc
  random_trajectory.cc
  object_catalog.cc)
target_link_libraries(neuropose_sim
  PUBLIC neuropose_build_flags neuropose_objects neuropose_geometry neuropose_events Eigen3::Eigen
    nlohmann_json::nlohmann_json absl::status absl::statusor opencv_core
  PRIVATE neuropose_io absl::strings opencv_calib3d opencv_imgproc)
