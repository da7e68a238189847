#!/usr/bin/env bash
# Clang's thread-safety analysis over every source whose locks carry Abseil's annotations
# (base/mutex.h): a guarded member touched without its lock, or a function called without the
# lock it requires, is an error. The build itself may be GCC's, which ignores the annotations, so
# each such file is compiled again, syntax only, by clang++ with its compile command from
# BUILD_DIR/compile_commands.json. Skips (77) without clang++ (tools/setup.sh tsan installs it).
#   thread_safety_test.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
source_dir=$1
build_dir=$2
command -v clang++ >/dev/null || { echo "SKIP: no clang++"; exit 77; }
command -v jq >/dev/null || { echo "SKIP: no jq"; exit 77; }
commands="$build_dir/compile_commands.json"
[ -f "$commands" ] || { echo "FAIL: no $commands" >&2; exit 1; }
# Every source that includes base/mutex.h, or a header of these folders that does.
pattern='#include "base/mutex.h"'
while read -r header; do pattern+="\\|#include \"$header\""; done \
  < <(cd "$source_dir" && grep -rl --include='*.h' '#include "base/mutex.h"' base fuzz server scheduler)
mapfile -t sources < <(cd "$source_dir" && grep -rl --include='*.cc' "$pattern" base fuzz server scheduler | sort)
[ ${#sources[@]} -gt 0 ] || { echo "FAIL: no annotated sources found" >&2; exit 1; }
checked=0
for source in "${sources[@]}"; do
  file="$(cd "$source_dir" && pwd)/$source"
  command=$(jq -r --arg f "$file" 'first(.[] | select(.file == $f) | .command) // empty' "$commands")
  [ -n "$command" ] || continue  # not built in this tree
  read -r -a words <<<"$command"
  args=()
  skip=0
  for word in "${words[@]:1}"; do
    if [ $skip -eq 1 ]; then skip=0; continue; fi
    case "$word" in
      -o | -MF | -MT) skip=1 ;;
      -MD | -c | -Wno-maybe-uninitialized | -Wno-restrict | -march=* | -fno-semantic-interposition) ;;
      *) args+=("$word") ;;
    esac
  done
  clang++ "${args[@]}" -c -fsyntax-only -Wno-unknown-warning-option -Wthread-safety \
    -Werror=thread-safety "$file"
  checked=$((checked + 1))
done
[ $checked -gt 0 ] || { echo "FAIL: none of ${sources[*]} is in $commands" >&2; exit 1; }
echo "ok: thread-safety analysis clean on $checked files"
