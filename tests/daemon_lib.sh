# Sourced by the script tests that run a neuroposed process. Sourcing it makes a temporary
# folder, $work, and removes it on exit, after stopping the daemon that start_daemon started;
# fail MESSAGE ends the test.
work=$(mktemp -d)
daemon_pid=
cleanup() {
  [[ -n $daemon_pid ]] && kill "$daemon_pid" 2>/dev/null && wait "$daemon_pid" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# start_daemon LOG COMMAND...: runs COMMAND (a neuroposed with --listen 127.0.0.1:0) in the
# background with its output in LOG, sets daemon_pid, and sets address to where it serves once
# it says so; returns non-zero when it has not within 10 s.
start_daemon() {
  local log=$1
  shift
  "$@" >"$log" 2>&1 &
  daemon_pid=$!
  address=
  for _ in $(seq 100); do
    address=$(sed -n 's/^neuroposed: serving on //p' "$log")
    [[ -n $address ]] && return 0
    sleep 0.1
  done
  return 1
}
