// How much slower this test run is than a release build: $NEUROPOSE_TEST_TIME_SCALE (the
// sanitizer runs of tools/setup.sh set it), 1 when unset or not a positive integer. Tests
// stretch their deadlines by it, or shrink their trial counts.
#pragma once

#include <cstdlib>

namespace neuropose::test_support {

inline int TimeScale() {
  static const int scale = [] {
    const char* value = std::getenv("NEUROPOSE_TEST_TIME_SCALE");
    return value != nullptr && std::atoi(value) > 0 ? std::atoi(value) : 1;
  }();
  return scale;
}

}  // namespace neuropose::test_support
