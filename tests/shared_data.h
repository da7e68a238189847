// Files of ../shared/data ($NEUROPOSE_SHARED_DATA, set by CTest); tests skip when absent.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

namespace neuropose::test_support {

// $NEUROPOSE_SHARED_DATA/RELATIVE, or "" when it is not there.
inline std::string SharedDataPath(const std::string& relative) {
  const char* shared = std::getenv("NEUROPOSE_SHARED_DATA");
  if (shared == nullptr) return "";
  const std::string path = std::string(shared) + "/" + relative;
  return std::filesystem::exists(path) ? path : "";
}

}  // namespace neuropose::test_support
