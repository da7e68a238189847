#!/bin/bash
# The Python client (python/) as a robot team installs it: a venv with Debian's system site
# packages (python3-grpcio, -protobuf, -numpy), `pip install --no-build-isolation`, then its
# pytest suite against a real neuroposed on loopback, and examples/python-client/solve.py.
# Usage: python_client_test.sh SOURCE_DIR NEUROPOSED
set -euo pipefail
source "$(dirname "$0")/daemon_lib.sh"
source=$(readlink -f "$1") daemon=$(readlink -f "$2")
python=/usr/bin/python3

# pip builds in the package's folder: a copy, laid out as in the tree (the proto and the
# project version beside it), so that parallel runs and the checkout stay clean.
mkdir -p "$work/src"
cp -r "$source/python" "$source/proto" "$source/CMakeLists.txt" "$work/src/"
"$python" -m venv --system-site-packages "$work/venv"
"$work/venv/bin/pip" install --no-build-isolation --no-index --quiet "$work/src/python" ||
  fail "pip install --no-build-isolation ./python failed"
version=$("$work/venv/bin/python" -c 'import neuropose; print(neuropose.__version__)')
[[ $version == "$("$daemon" --version | cut -d' ' -f2)" ]] || fail "package version $version"

(cd "$work" && NEUROPOSED="$daemon" "$work/venv/bin/python" -m pytest -q -p no:cacheprovider \
  "$work/src/python/tests") || fail "pytest"

start_daemon "$work/daemon.out" "$daemon" --listen 127.0.0.1:0 --metrics-listen off ||
  fail "neuroposed did not start: $(cat "$work/daemon.out")"
line=$("$work/venv/bin/python" "$source/examples/python-client/solve.py" "$address")
echo "$line"
"$python" - "$line" <<'PY'
import json, sys
answer = json.loads(sys.argv[1])
assert answer["ok"] is True, answer
assert len(answer["R"]) == 3 and abs(answer["t"][2] - 0.8) < 1e-3, answer
assert sorted(answer["inliers"]) == [0, 1, 2, 4, 5, 6, 7, 8, 10, 11], answer
PY
echo "ok: installed with pip, pytest passed, the example solved"
