#include "io/text_file.h"

#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace neuropose::io {

absl::StatusOr<std::string> ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace neuropose::io
