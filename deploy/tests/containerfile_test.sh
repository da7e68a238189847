#!/usr/bin/env bash
# The image's build stage copies every source folder the daemon's build reads: each top-level
# folder holding C++ sources, headers or a CMakeLists.txt (packaging/ holds only CMake), except
# those CMake adds only on request (fuzz, training) and those that are not built (examples). A
# folder added to the tree and forgotten here would break the image build, which no test runs
# without a container engine.
#   containerfile_test.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
containerfile="$root/deploy/image/Containerfile"
missing=()
for dir in "$root"/*/; do
  name="$(basename "$dir")"
  case "$name" in fuzz | training | examples | build* | third_party) continue ;; esac
  if [ -e "$dir/CMakeLists.txt" ] ||
    [ -n "$(find "$dir" -maxdepth 2 \( -name '*.h' -o -name '*.cc' \) -print -quit)" ]; then
    grep -qxF "COPY $name $name/" "$containerfile" || missing+=("$name")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "FAIL: deploy/image/Containerfile does not copy: ${missing[*]}" >&2
  exit 1
fi
echo "ok: the Containerfile copies every source folder"
