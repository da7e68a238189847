# Sourced by the script tests that run a neuroposed process.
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
