#!/usr/bin/env bash
# neuroposed as a process: its exit codes and messages, the ports it prints, the CLI's remote
# commands against it, and SIGTERM.
#   neuroposed_process_test.sh NEUROPOSED NEUROPOSE EXAMPLE_CONFIG
set -euo pipefail
readonly daemon_bin="$1" client_bin="$2" example_config="$3"
# shellcheck source=cli_test_lib.sh
source "$(dirname "$0")/cli_test_lib.sh"

expect_exit 2 "$daemon_bin" --config "$work/absent.json"
grep -q "cannot read config file" "$work/err" || fail "missing-config message: $(cat "$work/err")"
[ "$(wc -l <"$work/err")" -eq 1 ] || fail "expected a one-line message"
echo '{"queue": {"max_queued": "many"}}' >"$work/bad.json"
expect_exit 2 "$daemon_bin" --config "$work/bad.json"
grep -q 'queue.max_queued' "$work/err" || fail "bad-config message: $(cat "$work/err")"
expect_exit 4 "$client_bin" health --server 127.0.0.1:1 --deadline-ms 2000
expect_exit 1 "$client_bin" stream --demo-frames 2

# The example config, with both ports overridden to free ones.
"$daemon_bin" --config "$example_config" --listen 127.0.0.1:0 --metrics-listen off \
  >"$work/daemon.out" 2>"$work/daemon.err" &
daemon_pid=$!
for _ in $(seq 100); do grep -q "metrics on" "$work/daemon.out" && break; sleep 0.1; done
address="$(sed -n 's/^neuroposed: serving on //p' "$work/daemon.out")"
[ -n "$address" ] || fail "no address printed: $(cat "$work/daemon.out" "$work/daemon.err")"
grep -q "^neuroposed: metrics on off$" "$work/daemon.out" || fail "metrics line"
# A second daemon on the same port is refused.
expect_exit 3 "$daemon_bin" --listen "$address" --metrics-listen off
grep -q "cannot listen" "$work/err" || fail "port-taken message: $(cat "$work/err")"

expect_exit 0 "$client_bin" health --server "$address"
grep -qx SERVING "$work/out" || fail "health said $(cat "$work/out")"
expect_exit 0 "$client_bin" backends --server "$address"
grep -q '^loihi2 ' "$work/out" || fail "backends: $(cat "$work/out")"

cat >"$work/problems.jsonl" <<'JSONL'
{"id": "bad", "K": [[800,0,320],[0,800,240],[0,0,1]], "points2d": [[1,2]], "points3d": [[1,2,3]]}
JSONL
"$client_bin" stream --server 127.0.0.1:1 --demo-frames 1 --deadline-ms 1000 >/dev/null 2>&1 && fail "stream to nowhere succeeded"
expect_exit 3 "$client_bin" solve --server "$address" --input "$work/problems.jsonl"
grep -q '"ok":false' "$work/out" || fail "bad line: $(cat "$work/out")"
expect_exit 0 "$client_bin" stream --server "$address" --demo-frames 4 --backend loihi2
[ "$(grep -c '"chip":' "$work/out")" -eq 4 ] || fail "loihi2 results carry chip figures"
[ "$(grep -o '"sequence":[0-9]*' "$work/out" | tr '\n' ' ')" = '"sequence":1 "sequence":2 "sequence":3 "sequence":4 ' ] ||
  fail "stream order: $(cat "$work/out")"
# The request names the network: the paper's on cpu, v2 on loihi2.
expect_exit 0 "$client_bin" stream --server "$address" --demo-frames 2 --backend cpu --network paper
[ "$(grep -c '"ok":true' "$work/out")" -eq 2 ] || fail "paper network on cpu: $(cat "$work/out")"
expect_exit 0 "$client_bin" stream --server "$address" --demo-frames 2 --backend loihi2 --network v2
[ "$(grep -c '"chip":' "$work/out")" -eq 2 ] || fail "v2 on loihi2: $(cat "$work/out")"

# A stream the daemon ends early (here its deadline) ends the CLI even though its input stays
# open: a camera's pipe or a terminal may never send another line.
mkfifo "$work/camera"
sleep 30 >"$work/camera" &
holder_pid=$!
started=$SECONDS
rc=0
timeout 20 "$client_bin" stream --server "$address" --deadline-ms 1500 <"$work/camera" \
  >/dev/null 2>"$work/err" || rc=$?
kill "$holder_pid" 2>/dev/null || true
[ "$rc" -ne 124 ] || fail "stream kept waiting on its open input after the daemon ended it"
[ "$rc" -eq 3 ] || fail "stream ended early exited $rc (not 3, some failed): $(cat "$work/err")"
[ $((SECONDS - started)) -lt 10 ] || fail "stream took $((SECONDS - started)) s to end"
grep -qi "deadline" "$work/err" || fail "no deadline message: $(cat "$work/err")"

kill -TERM "$daemon_pid"
for _ in $(seq 100); do kill -0 "$daemon_pid" 2>/dev/null || break; sleep 0.1; done
kill -0 "$daemon_pid" 2>/dev/null && fail "daemon still running 10 s after SIGTERM"
wait "$daemon_pid" || fail "daemon exited non-zero after SIGTERM"
daemon_pid=""
grep -q "stopped; 0 queued jobs failed" "$work/daemon.err" || fail "$(cat "$work/daemon.err")"
echo PASS
