// Where an installed binary finds its data: beside itself under the install prefix
// (PREFIX/bin/neuroposed reads PREFIX/share/neuropose/...), so that a package or a
// `cmake --install --prefix P` tree works wherever it lands, and never reads the source tree
// it was built from.
#pragma once

#include <filesystem>
#include <optional>
#include <system_error>

#include <unistd.h>

namespace neuropose::base {

// PREFIX/share/neuropose when the running executable sits in PREFIX/bin and that folder
// exists; nullopt for a binary in a build tree.
inline std::optional<std::filesystem::path> InstalledDataDirectory() {
  std::error_code error;
  const std::filesystem::path executable = std::filesystem::read_symlink("/proc/self/exe", error);
  if (error || executable.parent_path().filename() != "bin") return std::nullopt;
  std::filesystem::path share = executable.parent_path().parent_path() / "share" / "neuropose";
  if (!std::filesystem::is_directory(share, error)) return std::nullopt;
  return share;
}

}  // namespace neuropose::base
