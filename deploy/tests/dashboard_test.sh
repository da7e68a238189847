#!/usr/bin/env bash
# The operator's view, for real: two replicas behind the local balancer under load, Debian's
# Prometheus scraping them with the alert rules loaded, and every PromQL query of the Grafana
# dashboard (panels and template variables) evaluated through Prometheus's HTTP API: each must
# parse and return data. Also promtool on the rules (check + unit tests) and the example config.
#   dashboard_test.sh NEUROPOSED NEUROPOSE
set -euo pipefail
readonly daemon_bin="$1" client_bin="$2"
readonly deploy="$(cd "$(dirname "$0")/.." && pwd)"
readonly dashboard="$deploy/grafana/neuropose.json"
readonly rules="$deploy/prometheus/neuropose-rules.yml"
work="$(mktemp -d)"
export NEUROPOSED="$daemon_bin" NEUROPOSE_CLUSTER_DIR="$work/cluster"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  "$deploy/local/cluster.sh" down >/dev/null 2>&1 || true
  [ -n "${KEEP:-}" ] || rm -rf "$work"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  exit 1
}
# shellcheck source=../../tests/prometheus_lib.sh
source "$deploy/../tests/prometheus_lib.sh"
command -v jq >/dev/null || fail "jq is not installed (tools/setup.sh installs it)"
command -v promtool >/dev/null || fail "promtool is not installed (Debian's prometheus has it)"

echo "== promtool"
promtool check rules "$rules"
(cd "$deploy/prometheus" && promtool test rules neuropose-rules.test.yml)
# The example config refers to the rules by a path relative to itself.
promtool check config "$deploy/prometheus/prometheus.yml"

echo "== load on two replicas"
"$deploy/local/cluster.sh" up 2 >"$work/up.out"
lb="$(sed -n 's/^LB=//p' "$work/up.out")"
targets="$(sed -n 's/^METRICS=\(.*\)/"\1"/p' "$work/up.out" | paste -sd,)"
cat >"$work/prometheus.yml" <<YAML
global:
  scrape_interval: 1s
  evaluation_interval: 1s
rule_files: ["$rules"]
scrape_configs:
  - job_name: neuroposed
    static_configs:
      - targets: [$targets]
YAML
start_prometheus "$work/prometheus.yml" "$work"

# Every backend, a stream, fallbacks (opencv-lm is not served by the default config) and
# server-side errors (opencv-lm without fallback is UNAVAILABLE).
"$client_bin" stream --server "$lb" --demo-frames 16 --backend any >/dev/null
"$client_bin" stream --server "$lb" --demo-frames 6 --backend loihi2 >/dev/null
"$client_bin" stream --server "$lb" --demo-frames 4 --backend opencv-epnp >/dev/null
"$client_bin" stream --server "$lb" --demo-frames 4 --backend opencv-lm --fallback >/dev/null
"$client_bin" stream --server "$lb" --demo-frames 2 --backend opencv-lm >/dev/null || true
# A stream held open while the panels are read, so that 'Active streams' has one.
mkfifo "$work/frames"
"$client_bin" stream --server "$lb" --input "$work/frames" >/dev/null 2>&1 &
pids+=($!)
exec 3>"$work/frames"

value() { prom_query "$1" | jq -r '.data.result[0].value[1] // empty'; }
expected=30  # jobs run: 16 + 6 + 4 + 4 (fallbacks, on cpu); the 2 UNAVAILABLE never ran
for _ in $(seq 100); do
  [ "$(value 'sum(neuropose_compute_seconds_count{job="neuroposed"})')" = "$expected" ] &&
    [ "$(value 'sum(neuropose_active_streams{job="neuroposed"})')" = "1" ] && break
  sleep 0.2
done
[ "$(value 'sum(neuropose_compute_seconds_count{job="neuroposed"})')" = "$expected" ] ||
  fail "Prometheus never saw the $expected jobs"
sleep 2  # two more scrapes, so that every rate() has two points after the load

echo "== the dashboard's queries"
substitute() {  # Grafana's variables, as the dashboard's 'All' would set them
  sed -e 's/\$__rate_interval/1m/g' -e 's/\$job/.+/g' -e 's/\$instance/.+/g'
}
panels=0
while IFS=$'\t' read -r title expr; do
  query="$(printf '%s' "$expr" | substitute)"
  answer="$(prom_query "$query")" || fail "'$title': Prometheus refused $query"
  [ "$(jq -r .status <<<"$answer")" = success ] || fail "'$title': $(jq -r .error <<<"$answer")"
  series="$(jq '.data.result | length' <<<"$answer")"
  [ "$series" -gt 0 ] || fail "'$title' returns no data: $query"
  echo "$title: $series series"
  panels=$((panels + 1))
done < <(jq -r '.panels[] | .title as $t | .targets[] | [$t, .expr] | @tsv' "$dashboard")
[ "$panels" -ge 12 ] || fail "the dashboard has only $panels queries"
# And the figures behind them are the load's.
[ "$(value 'sum(up{job="neuroposed"})')" = 2 ] || fail "Prometheus does not see 2 replicas up"
[ "$(value 'sum(neuropose_draining{job="neuroposed"})')" = 0 ] || fail "a replica says it drains"
[ "$(value 'sum(neuropose_fallbacks_total{requested_backend="opencv-lm"})')" = 4 ] ||
  fail "expected 4 fallbacks from opencv-lm"
[ "$(value 'sum(neuropose_requests_total{code="UNAVAILABLE"})')" = 2 ] ||
  fail "expected 2 UNAVAILABLE frames"

# Template variables: label_values(METRIC, LABEL) is Grafana's, not PromQL; ask the label API.
while IFS= read -r definition; do
  metric="$(sed -n 's/^label_values(\(.*\), *\([a-z_]*\))$/\1/p' <<<"$definition" | substitute)"
  label="$(sed -n 's/^label_values(.*, *\([a-z_]*\))$/\1/p' <<<"$definition")"
  [ -n "$label" ] || fail "unexpected variable query: $definition"
  count="$(curl -sf --get "http://127.0.0.1:$prom_port/api/v1/label/$label/values" \
    --data-urlencode "match[]=$metric" | jq '.data | length')"
  [ "$count" -gt 0 ] || fail "variable $label has no values"
  echo "variable $label: $count values"
done < <(jq -r '.templating.list[] | select(.type == "query") | .definition' "$dashboard")

echo "== the alert rules, loaded and evaluated by Prometheus"
rules_answer="$(curl -sf "http://127.0.0.1:$prom_port/api/v1/rules")"
loaded="$(jq '[.data.groups[].rules[]] | length' <<<"$rules_answer")"
[ "$loaded" -eq 5 ] || fail "Prometheus loaded $loaded rules, expected 5"
bad="$(jq -r '[.data.groups[].rules[] | select(.health != "ok") | .name] | join(", ")' <<<"$rules_answer")"
[ -z "$bad" ] || fail "rules not healthy: $bad"
# Every rule waits minutes ('for:') before it fires, so none may fire in this short run; when
# they fire is what promtool's unit tests above show.
firing="$(jq -r '[.data.groups[].rules[] | select(.state == "firing") | .name] | join(", ")' <<<"$rules_answer")"
[ -z "$firing" ] || fail "alerts fire on a healthy cluster: $firing"
exec 3>&-
echo "PASS"
