include(GoogleTest)

# One executable per part of the architecture; CTest runs each test case separately.
function(neuropose_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE ${NEUROPOSE_TEST_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "NEUROPOSE_SHARED_DATA=${PROJECT_SOURCE_DIR}/../shared/data")
endfunction()

set(NEUROPOSE_TEST_LIBS neuropose_backends neuropose_eval)
neuropose_test(geometry_test geometry_test.cc)
neuropose_test(neuropnp_test neuropnp_test.cc)

neuropose_test(cli_test cli_test.cc)
target_compile_definitions(cli_test PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
target_link_libraries(cli_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(cli_test neuropose)
neuropose_test(eval_test eval_test.cc)
neuropose_test(loihi2_model_test loihi2_model_test.cc)
neuropose_test(loihi2_executor_test loihi2_executor_test.cc)
neuropose_test(eval_loihi_test eval_loihi_test.cc)
target_compile_definitions(eval_loihi_test PRIVATE NEUROPOSE_CLI="$<TARGET_FILE:neuropose>")
target_link_libraries(eval_loihi_test PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(eval_loihi_test neuropose)
