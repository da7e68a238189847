add_library(neuropose_cli_lib problem_json.cc backend_flags.cc demo_frames.cc)
target_link_libraries(neuropose_cli_lib
  PUBLIC neuropose_backends neuropose_eval neuropose_io nlohmann_json::nlohmann_json absl::flags absl::statusor
  PRIVATE absl::strings)

add_executable(neuropose main.cc solve_command.cc demo_command.cc eval_command.cc
  events_command.cc event_flags.cc simulate_command.cc stack_image.cc remote_commands.cc service_client.cc
  pose_command.cc stack_pose_json.cc)
target_link_libraries(neuropose PRIVATE neuropose_cli_lib neuropose_client neuropose_eval neuropose_wire
  neuropose_events neuropose_sim neuropose_pipeline neuropose_spose_backends absl::strings absl::flags_parse absl::flags_usage absl::flags_config opencv_core opencv_imgcodecs)
