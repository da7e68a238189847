# AEDAT 4 needs flatbuffers (flatc and its headers, one version: Debian's 2.0.8), LZ4's frame
# API and zstd: Debian's flatbuffers-compiler, libflatbuffers-dev, liblz4-dev, libzstd-dev
# (tools/setup.sh installs them).
find_program(NEUROPOSE_FLATC flatc)
find_path(NEUROPOSE_FLATBUFFERS_INCLUDE flatbuffers/flatbuffers.h)
find_path(NEUROPOSE_LZ4_INCLUDE lz4frame.h)
find_library(NEUROPOSE_LZ4_LIBRARY lz4)
find_path(NEUROPOSE_ZSTD_INCLUDE zstd.h)
find_library(NEUROPOSE_ZSTD_LIBRARY zstd)
foreach(needed NEUROPOSE_FLATC:flatbuffers-compiler NEUROPOSE_FLATBUFFERS_INCLUDE:libflatbuffers-dev
    NEUROPOSE_LZ4_INCLUDE:liblz4-dev NEUROPOSE_LZ4_LIBRARY:liblz4-dev
    NEUROPOSE_ZSTD_INCLUDE:libzstd-dev NEUROPOSE_ZSTD_LIBRARY:libzstd-dev)
  string(REPLACE ":" ";" pair "${needed}")
  list(GET pair 0 variable)
  list(GET pair 1 package)
  if(NOT ${variable})
    message(FATAL_ERROR "AEDAT 4 support needs ${package} (${variable} not found): "
      "apt-get install flatbuffers-compiler libflatbuffers-dev liblz4-dev libzstd-dev, "
      "or run tools/setup.sh")
  endif()
endforeach()

# The AEDAT 4 flatbuffers, generated at build time into the build tree.
set(NEUROPOSE_AEDAT4_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(NEUROPOSE_AEDAT4_GENERATED ${NEUROPOSE_AEDAT4_GENERATED_DIR}/events/aedat4_generated.h)
add_custom_command(
  OUTPUT ${NEUROPOSE_AEDAT4_GENERATED}
  COMMAND ${NEUROPOSE_FLATC} --cpp --scoped-enums -o ${NEUROPOSE_AEDAT4_GENERATED_DIR}/events
    ${CMAKE_CURRENT_SOURCE_DIR}/aedat4.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/aedat4.fbs
  COMMENT "flatc: events/aedat4.fbs"
  VERBATIM)
add_custom_target(neuropose_aedat4_schema_gen DEPENDS ${NEUROPOSE_AEDAT4_GENERATED})
# The generated header ("events/aedat4_generated.h") and the flatbuffers headers, for the
# events library and for tests that build AEDAT 4 packets by hand. SYSTEM: generated code is not
# held to the project's warnings.
add_library(neuropose_aedat4_schema INTERFACE)
target_include_directories(neuropose_aedat4_schema SYSTEM INTERFACE
  ${NEUROPOSE_AEDAT4_GENERATED_DIR} ${NEUROPOSE_FLATBUFFERS_INCLUDE})
add_dependencies(neuropose_aedat4_schema neuropose_aedat4_schema_gen)

add_library(neuropose_events event_decoder.cc raw_format.cc evt2_decoder.cc evt3_decoder.cc
  csv_events.cc event_encoder.cc raw_encoders.cc event_file.cc event_stack.cc
  aedat4_format.cc aedat4_decoder.cc aedat4_encoder.cc ${NEUROPOSE_AEDAT4_GENERATED})
target_include_directories(neuropose_events SYSTEM PRIVATE
  ${NEUROPOSE_LZ4_INCLUDE} ${NEUROPOSE_ZSTD_INCLUDE})
target_link_libraries(neuropose_events
  PUBLIC neuropose_build_flags absl::status absl::statusor
  PRIVATE absl::strings neuropose_aedat4_schema ${NEUROPOSE_LZ4_LIBRARY}
    ${NEUROPOSE_ZSTD_LIBRARY})
