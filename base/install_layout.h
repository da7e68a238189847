// Where a binary finds its data. One built in the build tree reads the source tree (models/,
// ../shared/data) as configured; any other copy is installed, and reads PREFIX/share/neuropose
// beside its PREFIX/bin (a package, a `cmake --install --prefix P` tree, an image), wherever
// it lands, and never the source tree it was built from.
#pragma once

#include <algorithm>
#include <filesystem>
#include <optional>
#include <system_error>

namespace neuropose::base {

// PREFIX/share/neuropose for an installed binary (its executable is not inside the build
// tree, NEUROPOSE_BUILD_TREE); nullopt for one in the build tree. The folder may not exist:
// then what should be in it is reported missing, under its installed path.
inline std::optional<std::filesystem::path> InstalledDataDirectory() {
  std::error_code error;
  const std::filesystem::path executable =
      std::filesystem::weakly_canonical("/proc/self/exe", error);
  if (error) return std::nullopt;
  const std::filesystem::path build_tree =
      std::filesystem::weakly_canonical(NEUROPOSE_BUILD_TREE, error);
  if (!error) {
    const auto [tree_end, unused] =
        std::mismatch(build_tree.begin(), build_tree.end(), executable.begin(), executable.end());
    if (tree_end == build_tree.end()) return std::nullopt;  // inside the build tree
  }
  return executable.parent_path().parent_path() / "share" / "neuropose";
}

}  // namespace neuropose::base
