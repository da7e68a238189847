#!/usr/bin/env bash
# deploy/local/cluster.sh for real: three neuroposed replicas behind nginx on loopback, many
# clients through the balancer; then one replica drained by SIGTERM mid-load and one killed by
# SIGKILL mid-load.
#   cluster_test.sh NEUROPOSED NEUROPOSE
set -euo pipefail
readonly daemon_bin="$1" client_bin="$2"
readonly cluster="$(cd "$(dirname "$0")/.." && pwd)/local/cluster.sh"
work="$(mktemp -d)"
export NEUROPOSED="$daemon_bin" NEUROPOSE_CLUSTER_DIR="$work/cluster"
cleanup() {
  "$cluster" down >/dev/null 2>&1 || true
  [ -n "${KEEP:-}" ] || rm -rf "$work"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  [ -f "$work/cluster/nginx-error.log" ] && tail -5 "$work/cluster/nginx-error.log" >&2
  exit 1
}
command -v "${NGINX:-/usr/sbin/nginx}" >/dev/null || fail "nginx is not installed (tools/setup.sh installs it)"

# problems FILE CLIENT COUNT: JSON Lines PnP problems with ids CLIENT-k, projected exactly
# from a known pose (a rotation about y and a shift that change with k).
problems() {
  awk -v client="$2" -v count="$3" 'BEGIN {
    srand(7);
    for (k = 0; k < count; ++k) {
      a = 0.05 * (k % 11); c = cos(a); s = sin(a); tx = 0.1 * (k % 5) - 0.2; tz = 6;
      p2 = ""; p3 = "";
      for (i = 0; i < 12; ++i) {
        X = 2 * rand() - 1; Y = 2 * rand() - 1; Z = 2 * rand() - 1;
        x = c * X + s * Z + tx; y = Y; z = -s * X + c * Z + tz;
        p3 = p3 sprintf("%s[%.6f,%.6f,%.6f]", i ? "," : "", X, Y, Z);
        p2 = p2 sprintf("%s[%.6f,%.6f]", i ? "," : "", 800 * x / z + 320, 800 * y / z + 240);
      }
      printf "{\"id\":\"%s-%d\",\"K\":[[800,0,320],[0,800,240],[0,0,1]],\"points2d\":[%s],\"points3d\":[%s]}\n", client, k, p2, p3;
    }
  }' >"$1"
}

# ok_solves METRICS_ADDRESS: SolvePnP calls a replica answered OK (its own /metrics).
ok_solves() {
  curl -sf "http://$1/metrics" |
    awk '/^neuropose_requests_total\{/ && /rpc="SolvePnP"/ && /code="OK"/ {s += $2} END {print s + 0}'
}

start_cluster() {
  "$cluster" up 3 >"$work/up.out" || fail "cluster.sh up failed"
  lb="$(sed -n 's/^LB=//p' "$work/up.out")"
  mapfile -t metrics < <(sed -n 's/^METRICS=//p' "$work/up.out")
  [ -n "$lb" ] && [ "${#metrics[@]}" -eq 3 ] || fail "up printed: $(cat "$work/up.out")"
}

replica_pid() { awk '{print $1}' "$NEUROPOSE_CLUSTER_DIR/replica-$1.process"; }

# run_clients NAME CLIENTS COUNT [solve flags...]: CLIENTS concurrent CLIs, COUNT calls each,
# in the background; pids in client_pids.
run_clients() {
  local name="$1" clients="$2" count="$3"
  shift 3
  client_pids=()
  local c
  for c in $(seq "$clients"); do
    problems "$work/$name-$c.jsonl" "$name$c" "$count"
    timeout 120 "$client_bin" solve --server "$lb" --backend cpu --input "$work/$name-$c.jsonl" \
      "$@" >"$work/$name-$c.out" 2>"$work/$name-$c.err" &
    client_pids+=($!)
  done
}

# wait_clients: sets failed_clients to the number that exited non-zero; a timeout (124)
# fails the test. (Not in $(...): a subshell cannot wait for this shell's children.)
wait_clients() {
  local pid code
  failed_clients=0
  for pid in "${client_pids[@]}"; do
    code=0
    wait "$pid" || code=$?
    [ "$code" -eq 124 ] && fail "a client hung"
    [ "$code" -eq 0 ] || failed_clients=$((failed_clients + 1))
  done
}

# Every id of every input answered exactly once, in order.
check_answers() {  # check_answers NAME CLIENTS
  local c
  for c in $(seq "$2"); do
    diff <(sed 's/.*"id":"\([^"]*\)".*/\1/' "$work/$1-$c.jsonl") \
      <(sed 's/.*"id":"\([^"]*\)".*/\1/' "$work/$1-$c.out") >/dev/null ||
      fail "$1 client $c: answers do not match its requests one for one"
  done
}

wait_for_solves() {  # wait_for_solves METRICS MIN: until that replica answered MIN solves
  for _ in $(seq 200); do
    [ "$(ok_solves "$1")" -ge "$2" ] && return 0
    sleep 0.05
  done
  fail "replica $1 never reached $2 solves"
}

echo "== many clients through the balancer"
start_cluster
run_clients spread 8 25 --retries 0
wait_clients
[ "$failed_clients" -eq 0 ] || fail "a client saw errors: $(cat "$work"/spread-*.err)"
check_answers spread 8
[ "$(cat "$work"/spread-*.out | grep -c '"ok":true')" -eq 200 ] || fail "not every call succeeded"
total=0
for m in "${metrics[@]}"; do
  n="$(ok_solves "$m")"
  echo "replica $m answered $n"
  # Round robin over 200 calls: each replica gets about 67; 30 still shows every one took part.
  [ "$n" -ge 30 ] || fail "replica $m got $n of 200 calls: the load is not spread"
  total=$((total + n))
done
# A call run twice (on two replicas) would show here as more than 200.
[ "$total" -eq 200 ] || fail "the replicas answered $total calls for 200 sent"
timeout 60 "$client_bin" stream --server "$lb" --demo-frames 10 --backend cpu >"$work/stream.out" ||
  fail "a stream through the balancer failed"
[ "$(grep -c '"ok":true' "$work/stream.out")" -eq 10 ] || fail "the stream lost frames"

echo "== SIGTERM to one replica mid-load"
before_2="$(ok_solves "${metrics[1]}")"
before_3="$(ok_solves "${metrics[2]}")"
log_before="$(wc -l <"$NEUROPOSE_CLUSTER_DIR/nginx-access.log")"
# The CLI's default retries: gRPC 1.51 fails a call that reaches the replica in the instant its
# shutdown begins with CANCELLED (grpc/grpc#41785), and that call is retried; the others are
# moved by the balancer. How many needed the retry is counted from nginx's log below.
run_clients drain 6 60
wait_for_solves "${metrics[0]}" 80
drained_pid="$(replica_pid 1)"
kill -TERM "$drained_pid"
wait_clients
[ "$failed_clients" -eq 0 ] || fail "$failed_clients clients lost results: $(grep -h '"ok":false' "$work"/drain-*.out | head -3)"
check_answers drain 6
[ "$(cat "$work"/drain-*.out | grep -c '"ok":true')" -eq 360 ] || fail "not every call succeeded"
for _ in $(seq 100); do kill -0 "$drained_pid" 2>/dev/null || break; sleep 0.1; done
kill -0 "$drained_pid" 2>/dev/null && fail "the drained replica did not exit"
grep -q "stopped; 0 queued jobs failed" "$NEUROPOSE_CLUSTER_DIR/replica-1.log" ||
  fail "the drained replica failed work: $(tail -2 "$NEUROPOSE_CLUSTER_DIR/replica-1.log")"
after=$(($(ok_solves "${metrics[1]}") - before_2 + $(ok_solves "${metrics[2]}") - before_3))
retried="$(tail -n +"$((log_before + 1))" "$NEUROPOSE_CLUSTER_DIR/nginx-access.log" |
  grep -c 'SolvePnP.* grpc=\(1\|14\) ' || true)"
echo "after SIGTERM: 360 of 360 answered; the other two replicas took $after of them;" \
  "$retried attempts failed CANCELLED/UNAVAILABLE and were retried"
# Each client has one call in flight: at most 6 can be caught by the shutdown.
[ "$retried" -le 6 ] || fail "$retried attempts failed around the drain"
[ "$after" -gt 0 ] || fail "the others took no work"
"$cluster" down >/dev/null

echo "== SIGKILL to one replica mid-load"
start_cluster
run_clients kill 6 60 --retries 0
wait_for_solves "${metrics[1]}" 40
kill -KILL "$(replica_pid 2)"
wait_clients
check_answers kill 6
lost="$(cat "$work"/kill-*.out | grep -c '"ok":false' || true)"
# Each client has one call in flight, so the killed replica held at most one per client.
echo "after SIGKILL: $lost of 360 calls failed, $failed_clients clients saw an error"
[ "$lost" -le 6 ] || fail "$lost calls failed; the killed replica held at most 6"
if [ "$lost" -gt 0 ]; then
  grep -h '"ok":false' "$work"/kill-*.out | grep -v '"code":14' >/dev/null &&
    fail "a lost call did not fail UNAVAILABLE: $(grep -h '"ok":false' "$work"/kill-*.out | head -1)"
  # Retried (what --retries does by itself), each one is answered by a surviving replica.
  grep -h '"ok":false' "$work"/kill-*.out | sed 's/.*"id":"\([^"]*\)".*/\1/' >"$work/lost.ids"
  cat "$work"/kill-*.jsonl | grep -F -f <(sed 's/.*/"id":"&"/' "$work/lost.ids") >"$work/retry.jsonl"
  timeout 60 "$client_bin" solve --server "$lb" --retries 0 --input "$work/retry.jsonl" \
    >"$work/retry.out" || fail "the retried calls failed"
fi
# With the default retries, a client does not even see the dead replica.
run_clients after 2 20
wait_clients
[ "$failed_clients" -eq 0 ] || fail "calls failed after the kill: $(cat "$work"/after-*.err)"
"$cluster" status >"$work/status.out"
grep -q "^replica-2 - .* stopped$" "$work/status.out" || fail "status does not show the dead replica: $(cat "$work/status.out")"
"$cluster" down >/dev/null
[ -d "$NEUROPOSE_CLUSTER_DIR" ] && fail "down left its state behind"
echo "PASS"
