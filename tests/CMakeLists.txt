include(GoogleTest)

# One executable per part of the architecture; CTest runs each test case separately.
function(neuropose_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ${NEUROPOSE_TEST_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "NEUROPOSE_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data")
endfunction()

# tests/NAME.sh run with ARGN, stopped after TIMEOUT seconds.
function(neuropose_script_test name timeout)
  add_test(NAME ${name} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/${name}.sh ${ARGN})
  set_tests_properties(${name} PROPERTIES TIMEOUT ${timeout})
endfunction()

set(NEUROPOSE_TEST_LIBS neuropose_backends neuropose_eval)
neuropose_test(geometry_test geometry_test.cc)
neuropose_test(pose_covariance_test pose_covariance_test.cc)
neuropose_test(tracking_test tracking_test.cc)
neuropose_test(neuropnp_test neuropnp_test.cc)
neuropose_test(neuropnp_v2_test neuropnp_v2_test.cc)
neuropose_test(depth_weight_test depth_weight_test.cc)
neuropose_test(classical_backends_test classical_backends_test.cc)
neuropose_test(topology_test topology_test.cc)

neuropose_test(cli_test cli_test.cc)
target_compile_definitions(cli_test PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
target_link_libraries(cli_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(cli_test neuropose)
neuropose_test(eval_test eval_test.cc)
neuropose_test(stack_pose_test stack_pose_test.cc)
neuropose_test(loihi2_model_test loihi2_model_test.cc)
neuropose_test(loihi2_executor_test loihi2_executor_test.cc)
neuropose_test(eval_loihi_test eval_loihi_test.cc)
target_compile_definitions(eval_loihi_test PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
target_link_libraries(eval_loihi_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(eval_loihi_test neuropose)

neuropose_test(events_test events_test.cc)
target_link_libraries(events_test PRIVATE neuropose_events)
# AEDAT 4; builds packets by hand with the generated flatbuffers (neuropose_aedat4_schema).
neuropose_test(aedat4_test aedat4_test.cc)
target_link_libraries(aedat4_test PRIVATE neuropose_events neuropose_aedat4_schema)
neuropose_script_test(events_cli_test 120 $<TARGET_FILE:neuropose>
  ${PROJECT_SOURCE_DIR}/../shared/data)
set_tests_properties(events_cli_test PROPERTIES SKIP_RETURN_CODE 77)

neuropose_test(access_queue_test access_queue_test.cc)
target_link_libraries(access_queue_test PRIVATE neuropose_scheduler)
neuropose_test(solve_jobs_test solve_jobs_test.cc)
target_link_libraries(solve_jobs_test PRIVATE neuropose_server)

# Events to poses on the command line and through the daemon, with the shipped models/builtin.
neuropose_script_test(pose_cli_test 300 $<TARGET_FILE:neuropose>
  $<TARGET_FILE:neuroposed>)
neuropose_script_test(eval_pipeline_cli_test 300 $<TARGET_FILE:neuropose>
  ${PROJECT_SOURCE_DIR}/models ${PROJECT_SOURCE_DIR}/../shared/data)
neuropose_test(event_stream_test event_stream_test.cc)
target_link_libraries(event_stream_test PRIVATE neuropose_server neuropose_sim)
# A stream's event input driven by structure-aware random chunk sequences (a fixed seed).
neuropose_test(event_stream_fuzz_test event_stream_fuzz_test.cc)
target_link_libraries(event_stream_fuzz_test PRIVATE neuropose_server neuropose_sim)
# Hostile input on the stream path: time jumps, budgets, undecodable bytes, slot hogs, slow HTTP.
neuropose_test(stream_hardening_test stream_hardening_test.cc)
target_link_libraries(stream_hardening_test PRIVATE neuropose_server neuropose_sim neuropose_wire)
# The daemon giving freed memory back to the system.
neuropose_test(memory_release_test memory_release_test.cc)
target_link_libraries(memory_release_test PRIVATE neuropose_server)
# Objects by name and models whose landmarks stay in the reference data.
neuropose_test(object_catalog_test object_catalog_test.cc)
target_link_libraries(object_catalog_test PRIVATE neuropose_server neuropose_sim)
neuropose_test(object_symmetry_test object_symmetry_test.cc)
target_link_libraries(object_symmetry_test PRIVATE neuropose_sim)
# neuroposed end to end, by concern; tests/daemon_harness.h is what they share.
foreach(daemon_test daemon_api_test daemon_scheduling_test daemon_security_test
    daemon_lifecycle_test)
  neuropose_test(${daemon_test} ${daemon_test}.cc)
  target_link_libraries(${daemon_test}
    PRIVATE neuropose_server neuropose_wire neuropose_cli_lib absl::strings)
  target_compile_definitions(${daemon_test} PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
  add_dependencies(${daemon_test} neuropose)
endforeach()

neuropose_script_test(prometheus_scrape_test 120 $<TARGET_FILE:neuroposed>
  $<TARGET_FILE:neuropose>)

neuropose_script_test(neuroposed_process_test 120 $<TARGET_FILE:neuroposed>
  $<TARGET_FILE:neuropose> ${PROJECT_SOURCE_DIR}/server/neuroposed.json)
neuropose_script_test(daemon_layers_test 60 $<TARGET_FILE:neuroposed>)
# Clang's lock analysis over the annotated sources (skips without clang++: tools/setup.sh tsan
# installs it, so CI runs it).
neuropose_script_test(thread_safety_test 300 ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties(thread_safety_test PROPERTIES SKIP_RETURN_CODE 77)

neuropose_test(event_stack_test event_stack_test.cc)
target_link_libraries(event_stack_test PRIVATE neuropose_events)

# The fuzzers' invariant checks (fuzz/) on generated inputs, with any compiler and without
# libFuzzer, so that every CI run keeps them honest; tools/setup.sh fuzz does the fuzzing.
add_executable(fuzz_replay_test ${PROJECT_SOURCE_DIR}/fuzz/replay_main.cc
  ${PROJECT_SOURCE_DIR}/fuzz/fuzz_checks.cc ${PROJECT_SOURCE_DIR}/fuzz/seed_inputs.cc
  ${PROJECT_SOURCE_DIR}/fuzz/evt2_fuzzer.cc ${PROJECT_SOURCE_DIR}/fuzz/evt3_fuzzer.cc
  ${PROJECT_SOURCE_DIR}/fuzz/csv_fuzzer.cc ${PROJECT_SOURCE_DIR}/fuzz/aedat4_fuzzer.cc)
target_compile_definitions(fuzz_replay_test PRIVATE NEUROPOSE_FUZZ_REPLAY)
target_link_libraries(fuzz_replay_test PRIVATE neuropose_events neuropose_aedat4_schema
  absl::strings)
add_test(NAME fuzz_replay_test COMMAND fuzz_replay_test)
set_tests_properties(fuzz_replay_test PROPERTIES TIMEOUT 60
  ENVIRONMENT "NEUROPOSE_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data")

# The API fuzzer's target (fuzz/api_fuzzer.cc) on its committed corpus and on random scripts:
# the daemon in-process, every answer checked.
add_executable(api_fuzz_replay_test ${PROJECT_SOURCE_DIR}/fuzz/api_replay_main.cc
  ${NEUROPOSE_API_FUZZ_SOURCES})
target_compile_definitions(api_fuzz_replay_test PRIVATE NEUROPOSE_FUZZ_REPLAY)
target_link_libraries(api_fuzz_replay_test PRIVATE ${NEUROPOSE_API_FUZZ_LIBS})
add_test(NAME api_fuzz_replay_test COMMAND api_fuzz_replay_test)
set_tests_properties(api_fuzz_replay_test PROPERTIES TIMEOUT 300
  ENVIRONMENT "NEUROPOSE_API_CORPUS=${PROJECT_SOURCE_DIR}/fuzz/corpus/api")

neuropose_test(sim_test sim_test.cc)
target_link_libraries(sim_test PRIVATE neuropose_sim neuropose_io nlohmann_json::nlohmann_json)
# Files given to the CLI are never destroyed; write errors are failures.
neuropose_script_test(cli_files_test 60 $<TARGET_FILE:neuropose>)
neuropose_script_test(simulate_cli_test 300 $<TARGET_FILE:neuropose>
  ${PROJECT_SOURCE_DIR}/../shared/data)

# SPose's tests need none of the PnP backends.
set(NEUROPOSE_TEST_LIBS neuropose_spose_backends)
neuropose_test(spose_test spose_test.cc)
neuropose_test(spose_loihi2_test spose_loihi2_test.cc)
neuropose_test(spose_model_test spose_model_test.cc)
target_link_libraries(spose_model_test PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(spose_model_test PRIVATE NEUROPOSE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")

# The client library robots link (client/) against a real daemon, and the whole install:
# `cmake --install` to a prefix, examples/cpp-client built against it, the installed daemon
# serving it.
neuropose_test(client_test client_test.cc)
target_link_libraries(client_test
  PRIVATE neuropose_client neuropose_server neuropose_wire neuropose_cli_lib neuropose_sim)
# Tracked streams (SolveOptions.track) through the library and a real daemon.
neuropose_test(tracking_stream_test tracking_stream_test.cc)
target_link_libraries(tracking_stream_test
  PRIVATE neuropose_client neuropose_server neuropose_wire neuropose_cli_lib neuropose_sim)
target_compile_definitions(tracking_stream_test PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
add_dependencies(tracking_stream_test neuropose)
neuropose_script_test(client_install_test 300 ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
  ${CMAKE_GENERATOR})
# The Python client (python/): installed into a venv with pip, its pytest suite and example
# against a real daemon.
neuropose_script_test(python_client_test 300 ${PROJECT_SOURCE_DIR} $<TARGET_FILE:neuroposed>)
# Old clients keep working: earlier protos (tests/compat/) against this proto and this daemon.
neuropose_script_test(proto_compat_test 120 ${PROJECT_SOURCE_DIR} $<TARGET_FILE:neuroposed>)
