#!/usr/bin/env bash
# A real Prometheus (Debian's package) scrapes a loaded neuroposed on loopback; the test reads
# the daemon's metrics back through Prometheus's HTTP API.
#   prometheus_scrape_test.sh NEUROPOSED NEUROPOSE
set -euo pipefail
readonly daemon_bin="$1" client_bin="$2"
work="$(mktemp -d)"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# shellcheck source=prometheus_lib.sh
source "$(dirname "$0")/prometheus_lib.sh"

"$daemon_bin" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 >"$work/daemon.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do grep -q "metrics on" "$work/daemon.out" && break; sleep 0.1; done
address="$(sed -n 's/^neuroposed: serving on //p' "$work/daemon.out")"
metrics="$(sed -n 's/^neuroposed: metrics on //p' "$work/daemon.out")"
[ -n "$address" ] && [ -n "$metrics" ] || fail "daemon did not print its ports: $(cat "$work/daemon.out")"

cat >"$work/prometheus.yml" <<YAML
global:
  scrape_interval: 1s
scrape_configs:
  - job_name: neuroposed
    static_configs:
      - targets: ["$metrics"]
YAML
start_prometheus "$work/prometheus.yml" "$work"

# Load: a stream of 12 frames on any backend, 3 unary solves, and one bad request.
"$client_bin" stream --server "$address" --demo-frames 12 --backend any >"$work/stream.out"
[ "$(grep -c '"ok":true' "$work/stream.out")" -eq 12 ] || fail "stream lost results"
"$client_bin" stream --server "$address" --demo-frames 3 --backend opencv-epnp >/dev/null
echo '{"K": [[1,0,0],[0,1,0]], "points2d": [], "points3d": []}' |
  "$client_bin" solve --server "$address" >/dev/null || true

query() {  # query PROMQL -> the first sample's value, or empty
  prom_query "$1" |
    sed -n 's/.*"value":\[[^,]*,"\([^"]*\)".*/\1/p'
}
ok_total=""
for _ in $(seq 60); do
  ok_total="$(query 'sum(neuropose_requests_total{code="OK"})')"
  [ "${ok_total:-0}" = "15" ] && break
  sleep 0.5
done
[ "$ok_total" = "15" ] || fail "Prometheus sees $ok_total OK requests, expected 15"
echo "ok requests: $ok_total"

expect_value() {  # expect_value PROMQL -> must return a sample
  local value
  value="$(query "$1")"
  [ -n "$value" ] || fail "no data for: $1"
  echo "$1 = $value"
}
expect_value 'sum(neuropose_requests_total{code="OK",rpc="StreamPoses"})'
expect_value 'sum by (backend) (neuropose_energy_joules_total{source="modeled"})'
expect_value 'histogram_quantile(0.99, sum by (le) (neuropose_queue_wait_seconds_bucket))'
expect_value 'sum(neuropose_compute_seconds_count)'
expect_value 'neuropose_queue_depth{backend="any"}'
expect_value 'neuropose_backend_capacity{backend="loihi2"}'
expect_value 'neuropose_active_streams'
expect_value 'sum(neuropose_inlier_ratio_count)'
[ "$(query 'sum(neuropose_requests_total{code="INVALID_ARGUMENT"})')" = "" ] ||
  fail "the client rejected the bad line itself; the daemon should not have seen it"
[ "$(query 'sum(neuropose_compute_seconds_count)')" = "15" ] || fail "compute count != 15"
echo "PASS"
