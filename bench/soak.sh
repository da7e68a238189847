#!/usr/bin/env bash
# Soak and chaos: three neuroposed replicas behind the nginx balancer (deploy/local/cluster.sh),
# mixed load from bench/soak_load for MINUTES (default 30), replica 2 SIGKILLed at 40% of the
# run and replica 3 SIGTERMed at 67%; replica 1 serves throughout and its figures are the
# soak's. Writes OUT_DIR/soak.csv (one row a second), OUT_DIR/soak.svg (RSS, threads, fds and
# p99 over time) and OUT_DIR/summary.txt (the figures against issue 19's targets).
#
#   bench/soak.sh [MINUTES] [OUT_DIR]      (after tools/setup.sh bench, or any build with
#                                           NEUROPOSE_BUILD_BENCHMARKS=ON in build/)
# A benchmark, not a test: it takes the machine for the whole run.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
minutes="${1:-30}"
out="${2:-$repo/build/soak}"
[[ "$minutes" =~ ^[1-9][0-9]*$ ]] || { echo "soak.sh: MINUTES must be a positive integer" >&2; exit 2; }
load_bin="$repo/build/bench/soak_load"
[ -x "$load_bin" ] || { echo "soak.sh: $load_bin not built (tools/setup.sh bench)" >&2; exit 1; }
mkdir -p "$out"
export NEUROPOSE_CLUSTER_DIR="$out/cluster"
cluster="$repo/deploy/local/cluster.sh"

trap '"$cluster" down >/dev/null 2>&1 || true' EXIT
"$cluster" up 3 | tee "$out/cluster-up.txt"
lb="$(sed -n 's/^LB=//p' "$out/cluster-up.txt")"
pid_of() { awk '{print $1}' "$NEUROPOSE_CLUSTER_DIR/replica-$1.process"; }
pids="$(pid_of 1),$(pid_of 2),$(pid_of 3)"
seconds=$((minutes * 60))

echo "soak.sh: ${minutes} min of load on $lb (replicas $pids)"
"$load_bin" --target "$lb" --seconds "$seconds" --out "$out/soak.csv" --pids "$pids" \
  >"$out/load.txt" 2>&1 &
load_pid=$!
kill_at=$((seconds * 40 / 100))
term_at=$((seconds * 67 / 100))
sleep "$kill_at"
echo "soak.sh: t=${kill_at}s SIGKILL replica 2 (pid $(pid_of 2))"
kill -KILL "$(pid_of 2)"
sleep $((term_at - kill_at))
echo "soak.sh: t=${term_at}s SIGTERM replica 3 (pid $(pid_of 3))"
kill -TERM "$(pid_of 3)"
wait "$load_pid"
cat "$out/load.txt"
{
  echo "chaos: SIGKILL replica 2 at ${kill_at} s, SIGTERM replica 3 at ${term_at} s"
  cat "$out/load.txt"
  /usr/bin/python3 "$repo/bench/plot_soak.py" "$out/soak.csv" "$out/soak.svg" "$(pid_of 1)" \
    "$kill_at" "$term_at"
} | tee "$out/summary.txt"
