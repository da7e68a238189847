# Time and energy on the host, for every backend and stage that runs on the CPU.
add_library(neuropose_host_meters host_meters.cc)
target_link_libraries(neuropose_host_meters PUBLIC neuropose_build_flags PRIVATE absl::strings)

# The interface every backend implements, with its default guided solve (backend.h).
add_library(neuropose_backend_interface backend.cc)
target_link_libraries(neuropose_backend_interface
  PUBLIC neuropose_geometry neuropose_host_meters absl::statusor)

add_library(neuropose_backends
  registry.cc
  cpu/cpu_backend.cc
  cpu/cpu_executor.cc
  cpu/gradient_lanes.cc
  opencv/opencv_ransac_backend.cc
  opengv/opengv_backend.cc
  solve_job.cc
  tracked_solve.cc)
target_link_libraries(neuropose_backends
  PUBLIC neuropose_backend_interface neuropose_neuropnp neuropose_loihi2 neuropose_tracking
    absl::statusor
  PRIVATE absl::strings absl::str_format opencv_core opencv_calib3d opengv)
add_subdirectory(loihi2)

# SPose's executors, apart from the PnP backends so that the daemon links events only when it
# serves SPose.
add_library(neuropose_spose_backends cpu/spose_cpu_executor.cc loihi2/spose_chip_mapping.cc
  loihi2/spose_loihi2_executor.cc)
target_link_libraries(neuropose_spose_backends PUBLIC neuropose_spose neuropose_loihi2
  PRIVATE absl::strings absl::str_format)
