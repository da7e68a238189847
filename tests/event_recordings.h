// The real event recordings beside the project ($NEUROPOSE_SHARED_DATA, set by CTest to
// ../shared/data); tests skip when they are absent.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace neuropose::test_data {

// ../shared/data/events/NAME, or "" when the data folder is absent.
inline std::string RecordingPath(const std::string& name) {
  const char* shared = std::getenv("NEUROPOSE_SHARED_DATA");
  if (shared == nullptr) return "";
  const std::string path = std::string(shared) + "/events/" + name;
  return std::filesystem::exists(path) ? path : "";
}

}  // namespace neuropose::test_data
