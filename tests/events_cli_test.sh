#!/usr/bin/env bash
# neuropose events info/convert on the real EVT 3.0 recording: evt3 -> evt2 -> csv and
# evt3 -> csv give the same events; csv -> evt3 -> csv gives them back; a truncated copy fails.
# Usage: events_cli_test.sh NEUROPOSE SHARED_DATA_DIR. Skips (77) without the recording.
set -euo pipefail
cli=$1
input=$2/events/evt3_sample.raw
if [[ ! -f $input ]]; then
  echo "SKIP: $input is absent"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

"$cli" events info "$input" >"$work/info.txt"
grep -qx 'format: Prophesee RAW EVT 3.0 (evt3)' "$work/info.txt"
grep -qx 'resolution: 1280x720' "$work/info.txt"
grep -qx 'events: 219596' "$work/info.txt"
grep -qx 'on_events: 115532' "$work/info.txt"
grep -qx 'first_t_us: 11718656' "$work/info.txt"
grep -qx 'skipped: 0' "$work/info.txt"

"$cli" events convert "$input" --to evt2 --out "$work/a.raw" >/dev/null
"$cli" events convert "$work/a.raw" --to csv --out "$work/a.csv" >/dev/null
"$cli" events convert "$input" --to csv --out "$work/direct.csv" >/dev/null
cmp "$work/a.csv" "$work/direct.csv"
[[ $(head -1 "$work/direct.csv") == "t,x,y,p" ]]
[[ $(wc -l <"$work/direct.csv") -eq 219597 ]]
"$cli" events convert "$work/direct.csv" --to evt3 --out "$work/b.raw" >/dev/null
"$cli" events convert "$work/b.raw" --to csv --out "$work/b.csv" >/dev/null
cmp "$work/b.csv" "$work/direct.csv"
"$cli" events info "$work/a.raw" | grep -qx 'events: 219596'

# A truncated recording: a clear error and exit code 1.
head -c 1001 "$input" >"$work/cut.raw"
set +e
"$cli" events info "$work/cut.raw" 2>"$work/err.txt"
rc=$?
set -e
[[ $rc -eq 1 ]]
grep -q 'truncated' "$work/err.txt"
echo "events CLI round trips OK"
