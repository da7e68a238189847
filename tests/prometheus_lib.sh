# Sourced by tests that run Debian's Prometheus on loopback.
#   start_prometheus CONFIG WORKDIR: starts it, sets prom_port, appends its pid to pids.
#   prom_query PROMQL: the raw JSON answer of /api/v1/query.
# Prometheus cannot report a port it picked, so this tries free-looking ports until one binds.
start_prometheus() {
  local config="$1" dir="$2" attempt port pid
  command -v prometheus >/dev/null || fail "prometheus is not installed (tools/setup.sh installs it)"
  prom_port=""
  for attempt in $(seq 5); do
    port=$((20000 + RANDOM % 40000))
    (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && continue  # taken
    prometheus --config.file="$config" --storage.tsdb.path="$dir/tsdb-$attempt" \
      --web.listen-address="127.0.0.1:$port" >"$dir/prometheus-$attempt.log" 2>&1 &
    pid=$!
    for _ in $(seq 100); do
      curl -sf "http://127.0.0.1:$port/-/ready" >/dev/null 2>&1 && {
        prom_port="$port"
        break
      }
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    if [ -n "$prom_port" ]; then
      pids+=("$pid")
      return 0
    fi
    kill "$pid" 2>/dev/null || true
  done
  fail "prometheus did not start: $(tail -5 "$dir"/prometheus-*.log)"
}

prom_query() {
  curl -sf --get "http://127.0.0.1:$prom_port/api/v1/query" --data-urlencode "query=$1"
}
