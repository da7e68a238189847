// Paths under the test temporary directory that belong to this process alone. CTest runs each
// case of a test program as its own process, two at once under -j2, so a fixed name is shared by
// concurrent cases of one program: one removes or rewrites what the other is reading (a model
// half written made a daemon refuse to start, and the case then crashed on its missing stub).
#pragma once

#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

namespace neuropose::test_support {

inline std::string ProcessTempPath(const std::string& name) {
  return ::testing::TempDir() + "/" + name + "_" + std::to_string(getpid());
}

}  // namespace neuropose::test_support
