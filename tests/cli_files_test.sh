#!/usr/bin/env bash
# The CLI never destroys a file: an output that is the input, or two outputs on one path, are
# refused before anything is written; a failed run leaves an existing --out as it was and no
# temporary file behind; a device given as --out is written to, never removed; outputs get
# the usual mode; a write error on stdout is a failure with a message. Also the costs that grew
# with a number in a file: far-apart events are one quiet line for `pose`, not one per stack.
# Usage: cli_files_test.sh NEUROPOSE
set -euo pipefail
cli=$1
source "$(dirname "$0")/cli_test_lib.sh"
cd "$work"

printf 't,x,y,p\n100,1,2,1\n200,3,4,0\n' >a.csv
cp a.csv a.orig
printf 't,x,y,p\n100,1,2,1\nxx,3,4,0\n' >bad.csv

# The output is the input (also through another spelling of the path): refused, input intact.
expect_exit 1 "$cli" events convert a.csv --to csv --out a.csv
grep -q "is the input" err || fail "no 'is the input' message: $(cat err)"
expect_exit 1 "$cli" events convert a.csv --to csv --out ./sub/../a.csv
cmp a.csv a.orig || fail "events convert changed its input"
ln -s a.csv link.csv
expect_exit 1 "$cli" events convert link.csv --to csv --out a.csv
cmp a.csv a.orig || fail "events convert through a symlink changed its input"

# A failed convert leaves an existing output as it was, and no temporary file.
echo keep >out.csv
expect_exit 1 "$cli" events convert bad.csv --to csv --out out.csv
[ "$(cat out.csv)" = keep ] || fail "a failed convert changed --out"
if ls ./*.tmp-* >/dev/null 2>&1; then fail "a temporary file was left: $(ls ./*.tmp-*)"; fi

# A device as --out: written to and kept, on success and on failure.
if mknod null-copy c 1 3 2>/dev/null; then
  expect_exit 1 "$cli" events convert bad.csv --to csv --out null-copy
  [ -c null-copy ] || fail "a failed convert removed the device given as --out"
  expect_exit 0 "$cli" events convert a.csv --to csv --out null-copy
  [ -c null-copy ] || fail "convert replaced the device given as --out"
fi

# A new output gets the mode the umask gives, not a temporary file's 0600.
umask 022
expect_exit 0 "$cli" events convert a.csv --to csv --out new.csv
[ "$(stat -c %a new.csv)" = 644 ] || fail "new.csv has mode $(stat -c %a new.csv)"
cmp new.csv a.orig || fail "csv -> csv changed the events"

# simulate: --out and --truth on one file are refused before simulating; nothing is written.
expect_exit 1 "$cli" simulate --out same.raw --truth same.raw
grep -q "name the same file" err || fail "no 'same file' message: $(cat err)"
[ ! -e same.raw ] || fail "simulate wrote same.raw although it refused"

# simulate stopped by SIGTERM half-way: no partial output and no temporary file. (A run that
# finished before the signal is fine too: its file is complete.)
"$cli" simulate --out killed.raw --truth killed.jsonl --supersample 4 >/dev/null 2>&1 &
sim=$!
sleep 0.4
kill -TERM "$sim" 2>/dev/null || true
set +e
wait "$sim"
code=$?
set -e
if [ "$code" -ne 0 ]; then
  [ "$code" -eq 143 ] || fail "simulate stopped by SIGTERM exited $code"
  [ ! -e killed.raw ] && [ ! -e killed.jsonl ] || fail "a stopped simulate left a partial output"
  if ls ./*.tmp-* >/dev/null 2>&1; then fail "a stopped simulate left $(ls ./*.tmp-*)"; fi
fi

# Write errors on stdout fail with a message.
if [ -w /dev/full ]; then
  set +e
  "$cli" events info a.csv >/dev/full 2>err
  code=$?
  set -e
  [ "$code" -eq 1 ] || fail "events info > /dev/full exited $code"
  grep -q "writing standard output failed" err || fail "no write-error message: $(cat err)"
fi

# Two events 10^10 us apart: `events stack` finds no stack with events after the first, at
# once, and refuses an output that is its input.
printf 't,x,y,p\n100,1,2,1\n10000000100,3,4,0\n' >far.csv
expect_exit 1 "$cli" events stack far.csv --window-ms 50 --frames 5 --out far.csv
grep -q "is the input" err || fail "events stack wrote over its input: $(cat err)"
# `pose` on events 10^10 us apart: one line for the quiet run between them, not a million.
printf 't,x,y,p\n100,1,2,1\n10000000100,3,4,0\n10000100100,3,4,0\n' >far-pose.csv
expect_exit 0 "$cli" pose --events far-pose.csv --model builtin --solver opencv-epnp
[ "$(wc -l <out)" -lt 20 ] || fail "pose wrote $(wc -l <out) lines for two far-apart events"
grep -q '"error":"999995 stacks have no events: no pose"' out || fail "no quiet-run line: $(head -c 600 out)"
echo "cli_files_test: ok"
