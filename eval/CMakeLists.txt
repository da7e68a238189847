find_package(Threads REQUIRED)

add_library(neuropose_eval
  instances.cc
  tracking_sequence.cc
  fresh_dataset.cc
  pnp_experiment.cc
  report_util.cc
  statistics.cc
  report.cc
  loihi_experiment.cc
  loihi_report.cc
  pipeline_experiment.cc)
target_link_libraries(neuropose_eval
  PUBLIC neuropose_geometry neuropose_backends neuropose_pipeline neuropose_sim neuropose_io nlohmann_json::nlohmann_json absl::status
         absl::statusor
  PRIVATE neuropose_loihi2 absl::strings absl::str_format opencv_core opencv_imgproc opencv_imgcodecs
          Threads::Threads)
