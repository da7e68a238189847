# The objects the project knows: meshes, cameras and landmark files, and the catalog of objects by
# name. Below both the simulator and the served models, so that the daemon needs no simulator.
add_library(neuropose_objects triangle_mesh.cc object_files.cc object_catalog.cc symmetry.cc)
target_link_libraries(neuropose_objects
  PUBLIC neuropose_build_flags neuropose_geometry Eigen3::Eigen nlohmann_json::nlohmann_json
    absl::status absl::statusor
  PRIVATE neuropose_io absl::strings)
# Where the reference data lives beside the source tree ($NEUROPOSE_SHARED_DATA overrides it),
# for binaries in the build tree only (base/install_layout.h).
target_compile_definitions(neuropose_objects PRIVATE
  NEUROPOSE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data"
  NEUROPOSE_BUILD_TREE="${PROJECT_BINARY_DIR}")
