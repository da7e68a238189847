// Whole small files (configs, certificates, tokens) read into memory.
#pragma once

#include <string>

#include "absl/status/statusor.h"

namespace neuropose::io {

// The file's bytes; NOT_FOUND naming the path when it cannot be opened.
absl::StatusOr<std::string> ReadTextFile(const std::string& path);

}  // namespace neuropose::io
