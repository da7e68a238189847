#!/usr/bin/env bash
# deploy/systemd/ checked without a running systemd:
#   - `systemd-analyze verify` on the unit, with ExecStart pointed at the real binary (verify
#     insists that the binary exists); verify exits 0 on an unknown key and only prints a
#     warning, so any output at all counts as a failure. Negative checks prove that: a
#     misspelled option, a bad value and a missing binary must each be caught.
#   - `systemd-analyze security --offline=yes`: the exposure score must stay at or below
#     MAX_EXPOSURE (measured 1.1 on systemd 252; the unit without its sandbox scores 9.6). Skipped
#     with a reason when offline analysis cannot run here.
#   - the host config is one the daemon accepts (started on loopback with free ports, then
#     stopped with SIGTERM, exit 0), and TimeoutStopSec leaves a margin over its drain deadline.
#   systemd_test.sh NEUROPOSED
set -euo pipefail
[ $# -eq 1 ] || { echo "usage: systemd_test.sh NEUROPOSED" >&2; exit 2; }
daemon_bin="$(readlink -f "$1")"
readonly daemon_bin
here="$(cd "$(dirname "$0")/../systemd" && pwd)"
readonly here
readonly unit="$here/neuroposed.service" config="$here/neuroposed.json"
readonly MAX_EXPOSURE="${MAX_EXPOSURE:-1.5}"
readonly stop_margin_s=5

work="$(mktemp -d)"
daemon_pid=""
cleanup() {
  if [ -n "$daemon_pid" ] && kill -0 "$daemon_pid" 2>/dev/null; then
    kill -KILL "$daemon_pid" 2>/dev/null || true
    wait "$daemon_pid" 2>/dev/null || true
  fi
  [ -n "${KEEP:-}" ] || rm -rf "$work"
}
trap cleanup EXIT

passed=0
failed=0
pass() { echo "ok: $*"; passed=$((passed + 1)); }
fail() { echo "FAIL: $*" >&2; failed=$((failed + 1)); }

command -v systemd-analyze >/dev/null || { echo "FAIL: systemd-analyze not found" >&2; exit 1; }
[ -x "$daemon_bin" ] || { echo "FAIL: $1 is not an executable" >&2; exit 1; }
echo "systemd_test: $(systemd-analyze --version | head -1)"

# variant NAME [sed expressions...]: a copy of the unit, named neuroposed.service, in its own
# directory, with ExecStart on the real binary and the given edits. Prints its path.
variant() {
  local name="$1"
  shift
  mkdir -p "$work/$name"
  sed -e "s|^ExecStart=/usr/bin/neuroposed |ExecStart=$daemon_bin |" "$@" "$unit" \
    >"$work/$name/neuroposed.service"
  echo "$work/$name/neuroposed.service"
}

# verify_clean FILE: 0 when verify exits 0 and prints nothing; else prints what it said.
verify_clean() {
  local out rc=0
  out="$(cd "$(dirname "$1")" && systemd-analyze verify --man=no ./neuroposed.service 2>&1)" ||
    rc=$?
  [ "$rc" -eq 0 ] && [ -z "$out" ] && return 0
  printf '%s\n(exit %d)\n' "${out:-<no output>}" "$rc"
  return 1
}

# The rewrite must have hit exactly one line, or verify would check something else.
grep -qx 'ExecStart=/usr/bin/neuroposed --config /etc/neuropose/neuroposed.json' "$unit" ||
  fail "the unit's ExecStart is not '/usr/bin/neuroposed --config /etc/neuropose/neuroposed.json'"
real="$(variant real)"
[ "$(grep -c "^ExecStart=$daemon_bin " "$real")" -eq 1 ] || fail "ExecStart was not rewritten"

if out="$(verify_clean "$real")"; then
  pass "systemd-analyze verify: clean"
else
  fail "systemd-analyze verify on the unit said: $out"
fi

# Negative checks: each broken variant must be reported.
broken_misspelled="$(variant misspelled -e 's/^ProtectSystem=strict/ProtectSystm=strict/')"
broken_value="$(variant bad-value -e 's/^RestrictAddressFamilies=.*/RestrictAddressFamilies=AF_INET AF_NOPE/')"
broken_binary="$(variant no-binary -e "s|^ExecStart=$daemon_bin |ExecStart=$work/no-such-binary |")"
for broken in "$broken_misspelled" "$broken_value" "$broken_binary"; do
  what="$(basename "$(dirname "$broken")")"
  if ! grep -q -e ProtectSystm -e AF_NOPE -e no-such-binary "$broken"; then
    fail "negative check '$what': the edit did not apply"
  elif out="$(verify_clean "$broken")"; then
    fail "negative check '$what': verify reported nothing"
  else
    pass "negative check '$what' caught: $(echo "$out" | head -1)"
  fi
done

# Exposure score, offline (no bus, no PID 1 systemd needed).
# score_of FILE: the overall exposure, or nothing when the analysis cannot run.
score_of() {
  (cd "$(dirname "$1")" && systemd-analyze security --offline=yes --no-pager ./neuroposed.service \
    2>"$work/security.err") |
    sed -n 's/^→ Overall exposure level for neuroposed.service: \([0-9.]*\) .*/\1/p'
}
score="$(score_of "$real" || true)"
if [ -z "$score" ]; then
  echo "skip: systemd-analyze security --offline=yes did not report a score here:" \
    "$(head -2 "$work/security.err" | tr '\n' ' ')"
else
  if awk -v s="$score" -v max="$MAX_EXPOSURE" 'BEGIN { exit !(s <= max) }'; then
    pass "systemd-analyze security: exposure $score <= $MAX_EXPOSURE"
  else
    fail "systemd-analyze security: exposure $score > $MAX_EXPOSURE"
  fi
  # The threshold must be able to fail: the unit without its sandbox scores far above it.
  bare="$(variant bare -e '/^# Sandbox/,/^DevicePolicy/d' -e '/^DynamicUser=/d')"
  bare_score="$(score_of "$bare" || true)"
  if [ -n "$bare_score" ] && awk -v s="$bare_score" -v max="$MAX_EXPOSURE" 'BEGIN { exit !(s > max) }'; then
    pass "negative check: the unit without its sandbox scores $bare_score > $MAX_EXPOSURE"
  else
    fail "negative check: the unsandboxed unit scored '${bare_score}', not above $MAX_EXPOSURE"
  fi
fi

# TimeoutStopSec must exceed the config's drain deadline by the margin.
drain_ms="$(grep -o '"drain_deadline_ms": *[0-9]*' "$config" | grep -o '[0-9]*$' || true)"
drain_ms="${drain_ms:-10000}"
stop_s="$(sed -n 's/^TimeoutStopSec=\([0-9]*\)s\{0,1\}$/\1/p' "$unit")"
if [ -z "$stop_s" ]; then
  fail "TimeoutStopSec is not a plain number of seconds"
elif [ $((stop_s * 1000)) -ge $((drain_ms + stop_margin_s * 1000)) ]; then
  pass "TimeoutStopSec=${stop_s}s >= drain_deadline_ms ${drain_ms} + ${stop_margin_s}s"
else
  fail "TimeoutStopSec=${stop_s}s leaves less than ${stop_margin_s}s over drain_deadline_ms ${drain_ms}"
fi

# The host config: the daemon accepts it (addresses overridden to loopback, free ports).
"$daemon_bin" --config "$config" --listen 127.0.0.1:0 --metrics-listen 127.0.0.1:0 \
  >"$work/daemon.out" 2>"$work/daemon.err" &
daemon_pid=$!
for _ in $(seq 100); do
  grep -q '^neuroposed: metrics on' "$work/daemon.out" 2>/dev/null && break
  kill -0 "$daemon_pid" 2>/dev/null || break
  sleep 0.1
done
if grep -q '^neuroposed: serving on 127.0.0.1:' "$work/daemon.out"; then
  kill -TERM "$daemon_pid"
  rc=0
  wait "$daemon_pid" || rc=$?
  daemon_pid=""
  if [ "$rc" -eq 0 ]; then
    pass "the daemon accepts $(basename "$config") and exits 0 on SIGTERM"
  else
    fail "the daemon exited $rc on SIGTERM: $(cat "$work/daemon.err")"
  fi
else
  fail "the daemon did not start with $(basename "$config"): $(cat "$work/daemon.err")"
fi
grep -q '"listen": "0.0.0.0:50051"' "$config" && grep -q '"metrics_listen": "0.0.0.0:9464"' "$config" ||
  fail "$(basename "$config") does not listen on 0.0.0.0:50051 with metrics on 0.0.0.0:9464"

echo "systemd_test: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
