# libFuzzer targets, one per event reader and one for the API (NEUROPOSE_FUZZ=ON, clang; tools/setup.sh fuzz).
# The events library gets coverage, ASan and UBSan through neuropose_build_flags (top level).
add_library(neuropose_fuzz_checks STATIC fuzz_checks.cc seed_inputs.cc)
# seed_inputs.cc builds AEDAT 4 packets with the generated flatbuffers.
target_link_libraries(neuropose_fuzz_checks PUBLIC neuropose_events
  PRIVATE absl::strings neuropose_aedat4_schema)

foreach(fuzzer evt2_fuzzer evt3_fuzzer csv_fuzzer aedat4_fuzzer)
  add_executable(${fuzzer} ${fuzzer}.cc)
  target_link_libraries(${fuzzer} PRIVATE neuropose_fuzz_checks)
  target_link_options(${fuzzer} PRIVATE -fsanitize=fuzzer)
endforeach()

# The API: scripts of calls against the daemon in-process (api_fuzzer.cc).
add_executable(api_fuzzer ${NEUROPOSE_API_FUZZ_SOURCES})
target_link_libraries(api_fuzzer PRIVATE ${NEUROPOSE_API_FUZZ_LIBS})
target_link_options(api_fuzzer PRIVATE -fsanitize=fuzzer)

# Writes the seed corpora: small streams from our own encoders, and the first bytes of the
# real recordings when ../shared/data is there.
add_executable(make_fuzz_seeds make_seeds.cc)
target_link_libraries(make_fuzz_seeds PRIVATE neuropose_fuzz_checks absl::strings)
