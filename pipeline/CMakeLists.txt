# Events to pose: SPose on an event stack, then a PnP backend on its landmarks. Shared by the
# CLI (neuropose pose) and the daemon (StreamPoses with event chunks).
add_library(neuropose_pipeline pose_model.cc stack_pose.cc executor_pool.cc)
target_link_libraries(neuropose_pipeline
  PUBLIC neuropose_spose neuropose_spose_backends neuropose_backends neuropose_events
    neuropose_objects absl::statusor
  PRIVATE absl::strings)
# The source tree's models, for binaries in the build tree only (base/install_layout.h).
target_compile_definitions(neuropose_pipeline PRIVATE
  NEUROPOSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models" NEUROPOSE_BUILD_TREE="${PROJECT_BINARY_DIR}")
