# The Loihi 2 chip model: hardware profile, chip mapping, energy and latency.

# The profile data file is compiled in as a raw string literal (delimiter "np_profile": C++ allows
# at most 16 characters), so no runtime path is needed.
# Editing the file re-runs CMake (CMAKE_CONFIGURE_DEPENDS), which regenerates the source.
set(NEUROPOSE_LOIHI2_PROFILE_FILE ${CMAKE_CURRENT_SOURCE_DIR}/profiles/loihi2.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${NEUROPOSE_LOIHI2_PROFILE_FILE})
file(READ ${NEUROPOSE_LOIHI2_PROFILE_FILE} NEUROPOSE_LOIHI2_PROFILE_JSON)
string(FIND "${NEUROPOSE_LOIHI2_PROFILE_JSON}" ")np_profile\"" _delimiter_in_profile)
if(NOT _delimiter_in_profile EQUAL -1)
  message(FATAL_ERROR "${NEUROPOSE_LOIHI2_PROFILE_FILE} contains the raw string delimiter")
endif()
configure_file(embedded_profile.cc.in ${CMAKE_CURRENT_BINARY_DIR}/embedded_profile.cc @ONLY)

# The chip model (profile, mapping, energy) and the bit-accurate executor with its backend.
add_library(neuropose_loihi2
  hardware_profile.cc
  loihi2_options.cc
  chip_mapping.cc
  hypothesis_lanes.cc
  energy_model.cc
  fixed_point.cc
  loihi2_executor.cc
  loihi2_backend.cc
  ${CMAKE_CURRENT_BINARY_DIR}/embedded_profile.cc)
target_link_libraries(neuropose_loihi2
  PUBLIC neuropose_neuropnp neuropose_backend_interface neuropose_host_meters absl::statusor
    nlohmann_json::nlohmann_json
  PRIVATE absl::strings)
