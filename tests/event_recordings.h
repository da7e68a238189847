// The real event recordings beside the project (../shared/data/events); tests skip when they
// are absent.
#pragma once

#include <string>

#include "tests/shared_data.h"

namespace neuropose::test_data {

// ../shared/data/events/NAME, or "" when it is not there.
inline std::string RecordingPath(const std::string& name) {
  return SharedDataPath("events/" + name);
}

}  // namespace neuropose::test_data
