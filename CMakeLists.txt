cmake_minimum_required(VERSION 3.25)
project(neuropose VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# x86-64-v3 (AVX2 + FMA) rather than -march=native: the same arithmetic, hence the same results,
# on every machine of the kind, with or without AVX-512. Empty for the compiler's default.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(NEUROPOSE_ARCH "x86-64-v3" CACHE STRING "Target for -march")
else()
  set(NEUROPOSE_ARCH "" CACHE STRING "Target for -march")
endif()
option(NEUROPOSE_WERROR "Treat compiler warnings as errors" OFF)
option(NEUROPOSE_BUILD_BENCHMARKS "Build the Google Benchmark targets in bench/" ON)
set(NEUROPOSE_SANITIZE "" CACHE STRING "Sanitizers to build with: 'address,undefined' or 'thread'")

# Every dependency is a Debian 12 package (tools/setup.sh installs them).
find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(OpenCV 4 REQUIRED COMPONENTS core calib3d imgproc imgcodecs)
find_package(opengv REQUIRED CONFIG)
find_package(absl REQUIRED CONFIG)
find_package(nlohmann_json 3 REQUIRED CONFIG)
find_package(GTest REQUIRED)
find_package(Protobuf REQUIRED MODULE)
find_package(gRPC REQUIRED CONFIG)
find_package(prometheus-cpp REQUIRED CONFIG)

# Warnings and tuning, shared by every target of the project through one interface library.
add_library(neuropose_build_flags INTERFACE)
target_compile_options(neuropose_build_flags INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Wformat=2
  -Wimplicit-fallthrough -Wmisleading-indentation -Wnull-dereference
  # Designated initializers that leave members to their default initializers are intended;
  # GCC 12 warns about them under -Wextra.
  -Wno-missing-field-initializers)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 false positives at -O3: inside Eigen's fixed-size JacobiSVD (maybe-uninitialized)
  # and in std::string assignment (restrict, GCC bug 105329). Clang knows neither option.
  target_compile_options(neuropose_build_flags INTERFACE -Wno-maybe-uninitialized -Wno-restrict)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # Abseil's lock annotations (ABSL_GUARDED_BY, ABSL_EXCLUSIVE_LOCKS_REQUIRED) are checked by
  # clang only: the fuzz build (tools/setup.sh fuzz) checks them.
  target_compile_options(neuropose_build_flags INTERFACE -Wthread-safety)
endif()
if(NEUROPOSE_WERROR)
  target_compile_options(neuropose_build_flags INTERFACE -Werror)
endif()
if(NEUROPOSE_ARCH)
  target_compile_options(neuropose_build_flags INTERFACE -march=${NEUROPOSE_ARCH})
endif()
if(NEUROPOSE_SANITIZE)
  # -Wnull-dereference follows the optimizer's paths, which the sanitizers' checks change:
  # under -fsanitize=thread GCC 12 reports paths that cannot run (in nlohmann::json, gRPC). The
  # release build keeps the warning; the sanitizers check the dereferences at run time.
  target_compile_options(neuropose_build_flags INTERFACE
    -fsanitize=${NEUROPOSE_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all
    -Wno-null-dereference)
  target_link_options(neuropose_build_flags INTERFACE -fsanitize=${NEUROPOSE_SANITIZE})
endif()
# The one version (project(VERSION) above): neuropose/version.h, for --version, the daemon's
# ListBackends answer and the client library.
set(NEUROPOSE_VERSION_DIR ${PROJECT_BINARY_DIR}/version)
configure_file(base/version.h.in ${NEUROPOSE_VERSION_DIR}/neuropose/version.h @ONLY)
target_include_directories(neuropose_build_flags INTERFACE ${PROJECT_SOURCE_DIR}
  ${NEUROPOSE_VERSION_DIR})
include(GNUInstallDirs)

enable_testing()

# The API fuzzer's sources, shared by its libFuzzer target (fuzz/) and its CTest replay (tests/).
set(NEUROPOSE_API_FUZZ_SOURCES
  ${PROJECT_SOURCE_DIR}/fuzz/api_fuzzer.cc ${PROJECT_SOURCE_DIR}/fuzz/api_script.cc
  ${PROJECT_SOURCE_DIR}/fuzz/api_driver.cc ${PROJECT_SOURCE_DIR}/fuzz/api_checks.cc
  ${PROJECT_SOURCE_DIR}/fuzz/fuzz_checks.cc)
set(NEUROPOSE_API_FUZZ_LIBS neuropose_server neuropose_eval neuropose_wire neuropose_sim
  neuropose_events neuropose_io absl::strings)

add_subdirectory(io)
add_subdirectory(events)
add_subdirectory(geometry)
add_subdirectory(tracking)
add_subdirectory(objects)
add_subdirectory(sim)
add_subdirectory(neuropnp)
add_subdirectory(spose)
add_subdirectory(backends)
add_subdirectory(pipeline)
add_subdirectory(eval)
add_subdirectory(proto)
add_subdirectory(client)
add_subdirectory(scheduler)
add_subdirectory(server)
add_subdirectory(cli)
add_subdirectory(tests)
add_subdirectory(deploy)
add_subdirectory(packaging)
# The SPose trainer (tools/setup.sh train): libtorch, never needed by the product.
option(NEUROPOSE_TRAINING "Build the SPose trainer in training/ (needs libtorch-dev)" OFF)
if(NEUROPOSE_TRAINING)
  add_subdirectory(training)
endif()

# libFuzzer targets, one per event reader (tools/setup.sh fuzz). Clang only: the whole build is
# instrumented for coverage (fuzzer-no-link), ASan and UBSan; the fuzzers link libFuzzer.
option(NEUROPOSE_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(NEUROPOSE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "NEUROPOSE_FUZZ=ON needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
      "configure a fresh build directory with CC=clang CXX=clang++ (tools/setup.sh fuzz does)")
  endif()
  target_compile_options(neuropose_build_flags INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(neuropose_build_flags INTERFACE -fsanitize=address,undefined)
  # The executors' arithmetic loops compare weights and neuron states, not the input's
  # structure: tracing their comparisons took a third of the API fuzzer's time (perf) and
  # guides nothing. Their edges stay covered.
  foreach(numeric_library neuropose_backends neuropose_loihi2 neuropose_spose neuropose_spose_backends)
    target_compile_options(${numeric_library} PRIVATE -fno-sanitize-coverage=trace-cmp)
  endforeach()
  add_subdirectory(fuzz)
endif()
if(NEUROPOSE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED CONFIG)
  add_subdirectory(bench)
endif()
