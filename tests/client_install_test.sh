#!/bin/bash
# The install contract (issue 18): `cmake --install BUILD --prefix P` puts the daemon, the CLI,
# the client library, its headers and CMake package under P; examples/cpp-client configures
# and builds against P alone; the installed daemon serves from P's models (never the source
# tree) and answers the example's solve.
# Usage: client_install_test.sh BUILD_DIR SOURCE_DIR CMAKE_GENERATOR
set -euo pipefail
source "$(dirname "$0")/daemon_lib.sh"
build=$(readlink -f "$1") source=$(readlink -f "$2") generator=$3

prefix=$work/prefix
start=$(date +%s%N)
cmake --install "$build" --prefix "$prefix" >/dev/null
for f in bin/neuroposed bin/neuropose include/neuropose/client.h include/neuropose/version.h \
    include/neuropose/v1/pose_service.pb.h lib/cmake/neuropose/neuroposeConfig.cmake \
    share/neuropose/proto/neuropose/v1/pose_service.proto share/neuropose/models/builtin/model.json \
    etc/neuropose/neuroposed.json lib/systemd/system/neuroposed.service; do
  [[ -e $prefix/$f ]] || fail "the install has no $f"
done
ls "$prefix"/lib*/libneuropose-client.a >/dev/null || fail "the install has no libneuropose-client.a"

# The example sees only the prefix: a copy of its folder, outside the source tree.
cp -r "$source/examples/cpp-client" "$work/example"
cmake -S "$work/example" -B "$work/example-build" -G "$generator" \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$work/configure.log" 2>&1 ||
  { cat "$work/configure.log"; fail "the example does not configure against the prefix"; }
cmake --build "$work/example-build" >"$work/build.log" 2>&1 ||
  { cat "$work/build.log"; fail "the example does not build against the prefix"; }
end=$(date +%s%N)
echo "install + example build: $(( (end - start) / 1000000 )) ms"

# The installed daemon, from a folder without the source tree's paths in its environment.
start_daemon "$work/daemon.log" env -u NEUROPOSE_SHARED_DATA -u NEUROPOSE_MODELS_DIR \
  "$prefix/bin/neuroposed" --listen 127.0.0.1:0 --metrics-listen off ||
  { cat "$work/daemon.log"; fail "the installed daemon did not start"; }
grep -q "models builtin" "$work/daemon.log" || { cat "$work/daemon.log"; fail "no models from the prefix"; }
if grep -q "$source" "$work/daemon.log"; then
  cat "$work/daemon.log"; fail "the installed daemon looked in the source tree"
fi
# A copy of the daemon alone, away from the build tree and any share/ folder: it says that it
# has no models and where it looked, and still never reads the source tree.
mkdir -p "$work/lone"
cp "$prefix/bin/neuroposed" "$work/lone/"
env -u NEUROPOSE_SHARED_DATA -u NEUROPOSE_MODELS_DIR "$work/lone/neuroposed" \
  --listen 127.0.0.1:0 --metrics-listen off >"$work/lone.log" 2>&1 &
lone_pid=$!
for _ in $(seq 1 100); do grep -q "^neuroposed: models" "$work/lone.log" && break; sleep 0.1; done
kill "$lone_pid" && wait "$lone_pid" || true
grep -q "no models folder at $work/share/neuropose/models" "$work/lone.log" ||
  { cat "$work/lone.log"; fail "a lone daemon does not say where it looked for models"; }
if grep -q "$source" "$work/lone.log"; then
  cat "$work/lone.log"; fail "a lone daemon looked in the source tree"
fi

[[ $("$prefix/bin/neuroposed" --version) == "neuroposed $("$prefix/bin/neuropose" --version | cut -d' ' -f2)" ]] ||
  fail "the daemon's and the CLI's versions differ"

line=$("$work/example-build/solve_one" "$address")
echo "$line"
/usr/bin/python3 - "$line" <<'PY'
import json, sys
answer = json.loads(sys.argv[1])
assert answer["ok"] is True, answer
assert len(answer["R"]) == 3 and all(len(row) == 3 for row in answer["R"]), answer
assert abs(answer["t"][2] - 0.8) < 1e-3, answer
# The cube's two wrong correspondences (3 and 9) are not inliers; the other ten are.
assert sorted(answer["inliers"]) == [0, 1, 2, 4, 5, 6, 7, 8, 10, 11], answer
PY
# And it says why when the daemon is not there.
if "$work/example-build/solve_one" 127.0.0.1:1 >"$work/nowhere.json"; then
  fail "solve_one succeeded without a daemon"
fi
grep -q '"ok": false' "$work/nowhere.json" || fail "no error line without a daemon"
echo "ok: installed, example built against the prefix, installed daemon answered"
