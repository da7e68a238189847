#!/usr/bin/env bash
# The daemon holds only what serving needs: no simulator, evaluation or training code is linked
# into it (a served model reads its camera and object through objects/, not sim/).
# Usage: daemon_layers_test.sh NEUROPOSED
set -euo pipefail
daemon=$1
symbols=$(mktemp)
trap 'rm -f "$symbols"' EXIT
nm -C "$daemon" >"$symbols"
grep -q "neuropose::server::" "$symbols" || { echo "FAIL: no server symbols in $daemon" >&2; exit 1; }
for layer in sim eval training cli client; do
  if grep -q "neuropose::${layer}::" "$symbols"; then
    echo "FAIL: $daemon links neuropose::${layer}:: code, e.g.:" >&2
    grep -m 3 "neuropose::${layer}::" "$symbols" >&2
    exit 1
  fi
done
echo "ok: $daemon links no sim, eval, training, cli or client code"
