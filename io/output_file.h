// Files a command writes, written so that a failure never destroys anything: a regular file (or
// a path not there yet) is written to a temporary file beside it and renamed into place only by
// Commit(), so a failed or killed run leaves the old file as it was and no partial one (SIGINT,
// SIGTERM and SIGHUP remove the temporary file too, where nothing else handles them); anything
// else (a device, a pipe) is written to directly and never removed or replaced.
#pragma once

#include <fstream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace neuropose::io {

class OutputFile {
 public:
  // INVALID_ARGUMENT for an empty path or a directory; NOT_FOUND/PERMISSION_DENIED-like errors
  // (as UNAVAILABLE, with the reason) when the temporary file cannot be made beside it.
  static absl::StatusOr<std::unique_ptr<OutputFile>> Open(const std::string& path,
                                                          bool binary = true);
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  // Without a successful Commit: removes the temporary file (never the target).
  ~OutputFile();

  std::ostream& stream() { return out_; }
  const std::string& path() const { return path_; }
  // Flushes and closes, checking every write; then renames the temporary file into place.
  // DATA_LOSS naming the path when a write, the close or the rename failed (the target is then
  // untouched).
  absl::Status Commit();

 private:
  OutputFile(std::string path, std::string temporary, bool binary);

  std::string path_;
  std::string temporary_;  // "" when writing to a non-regular file directly
  int pending_slot_ = -1;  // its entry in the table a signal's cleanup reads
  std::ofstream out_;
  bool committed_ = false;
};

// INVALID_ARGUMENT naming both roles when an output is the same file as an input or as another
// output (the same inode, or for paths not there yet the same normalized path). Call it before
// anything is written. `inputs` and `outputs` are (role, path) pairs, e.g. {"--out", "a.raw"};
// empty paths are skipped.
absl::Status CheckOutputsAreDistinct(
    const std::vector<std::pair<std::string, std::string>>& inputs,
    const std::vector<std::pair<std::string, std::string>>& outputs);

}  // namespace neuropose::io
