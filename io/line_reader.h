// JSON Lines input for the CLI: an input file opened with a check that it is one (not a
// directory), and lines read with a cap, so that a file without newlines (/dev/zero, a huge
// line) ends the input with an error instead of growing without bound.
#pragma once

#include <cstdint>
#include <fstream>
#include <istream>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace neuropose::io {

// The longest line the CLI reads: a problem of the daemon's 4096 points is ~200 kB.
inline constexpr size_t kMaxLineBytes = size_t{64} << 20;

// `path` opened for reading; INVALID_ARGUMENT for a directory, NOT_FOUND when it cannot be
// opened.
absl::StatusOr<std::unique_ptr<std::ifstream>> OpenInputFile(const std::string& path);

class LineReader {
 public:
  explicit LineReader(std::istream& in, size_t max_bytes = kMaxLineBytes)
      : in_(in), max_bytes_(max_bytes) {}

  // The next line, without its '\n'. False at the end of the input, or when a line is longer
  // than the cap (status() is then RESOURCE_EXHAUSTED naming the line) or the read failed
  // (DATA_LOSS).
  bool Next(std::string& line);
  const absl::Status& status() const { return status_; }
  int64_t line_number() const { return line_number_; }

 private:
  std::istream& in_;
  const size_t max_bytes_;
  int64_t line_number_ = 0;
  absl::Status status_;
};

}  // namespace neuropose::io
