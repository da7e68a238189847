#include "io/line_reader.h"

#include <sys/stat.h>

#include "absl/strings/str_cat.h"

namespace neuropose::io {

absl::StatusOr<std::unique_ptr<std::ifstream>> OpenInputFile(const std::string& path) {
  struct stat info;
  if (::stat(path.c_str(), &info) == 0 && S_ISDIR(info.st_mode)) {
    return absl::InvalidArgumentError(absl::StrCat(path, " is a directory, not a file"));
  }
  auto file = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!*file) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  return file;
}

bool LineReader::Next(std::string& line) {
  line.clear();
  if (!status_.ok()) return false;
  std::streambuf* buffer = in_.rdbuf();
  if (buffer == nullptr) return false;
  bool any = false;
  for (;;) {
    const int c = buffer->sbumpc();
    if (c == std::char_traits<char>::eof()) break;
    any = true;
    if (c == '\n') break;
    if (line.size() >= max_bytes_) {
      status_ =
          absl::ResourceExhaustedError(absl::StrCat("line ", line_number_ + 1, " is longer than ",
                                                    max_bytes_ >> 20, " MiB: not JSON Lines?"));
      line.clear();
      return false;
    }
    line.push_back(static_cast<char>(c));
  }
  if (!any) return false;
  ++line_number_;
  return true;
}

}  // namespace neuropose::io
