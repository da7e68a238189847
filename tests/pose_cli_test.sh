#!/usr/bin/env bash
# Events to poses from the command line: `neuropose pose` on a simulated recording of the
# built-in scene (one JSON line per stack, the documented fields, loihi2's modeled figures),
# its errors (exit 1, one line), and the same recording streamed to a running neuroposed with
# `neuropose stream --events`, which must give the same landmarks and poses.
#   pose_cli_test.sh NEUROPOSE NEUROPOSED [MODEL]   (model: "builtin", under models/ or
#   $NEUROPOSE_MODELS_DIR)
set -euo pipefail
readonly cli="$1" daemon_bin="$2" model="${3:-builtin}"
# shellcheck source=cli_test_lib.sh
source "$(dirname "$0")/cli_test_lib.sh"

# 1 s of the built-in scene; stacks every 5 frames end at 50, 100, ..., 1000 ms.
"$cli" simulate --out "$work/a.raw" --truth "$work/truth.jsonl" --stride 5 >/dev/null
"$cli" pose --events "$work/a.raw" --model "$model" --stride 5 --solver opencv-epnp \
  >"$work/cpu.jsonl" 2>"$work/cpu.err"
[ "$(wc -l <"$work/cpu.jsonl")" -eq 20 ] || fail "expected 20 stacks: $(cat "$work/cpu.err")"
jq -e -s --slurpfile truth "$work/truth.jsonl" '
  length == 20 and ([.[].t_us] == [$truth[].t_us]) and
  all(.[]; .backend == "cpu" and (.points2d | length) == 17 and (.confidence | length) == 17 and
    (.time_ms > 0) and (.energy.spose_j > 0) and (.energy.total_j >= .energy.spose_j) and
    (.energy.spose_source | startswith("modeled") or startswith("measured")) and
    (.spose.synaptic_ops > 0) and
    (if .ok then (.R | length) == 3 and (.t | length) == 3 and (.inliers | length) >= 4 and
       .solver == "opencv-epnp" else (.error | length) > 0 end))' "$work/cpu.jsonl" >/dev/null ||
  fail "pose lines do not have the documented shape: $(head -c 600 "$work/cpu.jsonl")"
[ "$(jq -s '[.[] | select(.ok)] | length' "$work/cpu.jsonl")" -ge 10 ] ||
  fail "fewer than half the stacks got a pose"

# Any supported format: the same events as CSV or AEDAT 4 give the same lines.
for format in csv aedat4; do
  "$cli" events convert "$work/a.raw" --to "$format" --out "$work/a.$format" >/dev/null
  "$cli" pose --events "$work/a.$format" --model "$model" --stride 5 --solver opencv-epnp \
    >"$work/$format.jsonl" 2>/dev/null
  [ "$(jq -c '[.t_us, .points2d, .inliers]' "$work/$format.jsonl")" = \
    "$(jq -c '[.t_us, .points2d, .inliers]' "$work/cpu.jsonl")" ] || fail "$format differs from RAW"
done

# loihi2 runs both stages and says what they would cost on the chip (modeled).
"$cli" pose --events "$work/a.raw" --model "$model" --stride 10 --backend loihi2 \
  >"$work/loihi2.jsonl" 2>"$work/loihi2.err"
grep -q "SPose on loihi2" "$work/loihi2.err" || fail "no chip report: $(cat "$work/loihi2.err")"
jq -e -s 'length == 10 and all(.[]; .backend == "loihi2" and .spose.chip.source == "modeled" and
    .spose.chip.chips >= 1 and .spose.chip.chip_time_s > 0 and .spose.chip.saturations == 0 and
    (.energy.spose_source | startswith("modeled")) and
    (if .ok then .pnp.chip.source == "modeled" else true end))' "$work/loihi2.jsonl" >/dev/null ||
  fail "loihi2 lines lack their chip figures: $(head -c 600 "$work/loihi2.jsonl")"
# The integer datapath gives the cpu executor's landmarks (QAT weights: exact).
"$cli" pose --events "$work/a.raw" --model "$model" --stride 10 --solver opencv-epnp \
  >"$work/cpu10.jsonl" 2>/dev/null
[ "$(jq -c '.points2d' "$work/loihi2.jsonl")" = "$(jq -c '.points2d' "$work/cpu10.jsonl")" ] ||
  fail "loihi2 and cpu landmarks differ"

# Bad input: exit 1 with one line.
expect_exit 1 "$cli" pose --model "$model"
grep -q -- "--events is required" "$work/err" || fail "$(cat "$work/err")"
# A model that records its envelope says where it was trained to hold (the built-in one
# predates envelopes); the mustard model needs the reference mesh.
if "$cli" pose --events "$work/a.raw" --model mustard --stride 10 >/dev/null 2>"$work/err"; then
  grep -q "model mustard was trained in its envelope epose-like: standing upright" "$work/err" ||
    fail "no envelope line: $(cat "$work/err")"
else
  grep -q "meshes/mustard_bottle.obj" "$work/err" || fail "$(cat "$work/err")"
  echo "pose_cli_test: mustard mesh absent, its envelope line not checked"
fi
expect_exit 1 "$cli" pose --events "$work/a.raw" --model no-such-model
grep -q "no model 'no-such-model'" "$work/err" || fail "$(cat "$work/err")"
expect_exit 1 "$cli" pose --events "$work/absent.raw" --model "$model"
expect_exit 1 "$cli" pose --events "$work/a.raw" --model "$model" --window-ms 40
grep -q "takes stacks of 5 frames of 10 ms" "$work/err" || fail "$(cat "$work/err")"
expect_exit 1 "$cli" pose --events "$work/a.raw" --model "$model" --backend opencv-epnp
expect_exit 1 "$cli" pose --events "$work/a.raw" --model "$model" --solver nope
head -c 1000 "$work/a.raw" >"$work/cut.raw"
expect_exit 0 "$cli" pose --events "$work/cut.raw" --model "$model"  # too short for a stack
# Besides the model's envelope, only the summary.
[ "$(grep -vc "trained in its envelope" "$work/err")" -eq 1 ] ||
  fail "expected a one-line summary: $(cat "$work/err")"

# The same recording through the daemon: the same landmarks and poses.
"$daemon_bin" --listen 127.0.0.1:0 --metrics-listen off >"$work/daemon.out" 2>"$work/daemon.err" &
daemon_pid=$!
for _ in $(seq 100); do grep -q "^neuroposed: models" "$work/daemon.out" && break; sleep 0.1; done
address="$(sed -n 's/^neuroposed: serving on //p' "$work/daemon.out")"
[ -n "$address" ] || fail "daemon did not start: $(cat "$work/daemon.err")"
grep -q "^neuroposed: models .*$model" "$work/daemon.out" || fail "$(cat "$work/daemon.out")"
"$cli" stream --server "$address" --events "$work/a.raw" --model "$model" --stride 5 \
  --backend opencv-epnp >"$work/stream.jsonl" 2>"$work/stream.err" ||
  fail "stream failed: $(cat "$work/stream.err")"
[ "$(wc -l <"$work/stream.jsonl")" -eq 20 ] || fail "stream: $(cat "$work/stream.err")"
[ "$(jq -c '[.t_us, .points2d, .inliers]' "$work/stream.jsonl")" = \
  "$(jq -c '[.t_us, .points2d, .inliers]' "$work/cpu.jsonl")" ] || fail "stream and pose differ"
jq -e -s --slurpfile local "$work/cpu.jsonl" '
  [range(length) as $i | select(.[$i].ok) |
    ([.[$i].t, $local[$i].t] | transpose | map(.[0] - .[1] | fabs) | max)] | max < 1e-9' \
  "$work/stream.jsonl" >/dev/null || fail "stream and pose translations differ"
# --realtime paces the chunks by their timestamps: 1 s of events takes at least ~1 s to send.
start_ns=$(date +%s%N)
"$cli" stream --server "$address" --events "$work/a.raw" --model "$model" --stride 10 \
  --backend opencv-epnp --realtime >"$work/realtime.jsonl" 2>"$work/realtime.err" ||
  fail "realtime stream: $(cat "$work/realtime.err")"
elapsed_ms=$((($(date +%s%N) - start_ns) / 1000000))
[ "$(wc -l <"$work/realtime.jsonl")" -eq 10 ] || fail "realtime: $(cat "$work/realtime.err")"
[ "$elapsed_ms" -ge 900 ] || fail "--realtime sent 1 s of events in $elapsed_ms ms"
expect_exit 1 "$cli" stream --server "$address" --events "$work/absent.raw" --model "$model"
kill -TERM "$daemon_pid"
wait "$daemon_pid" || fail "daemon exit $?"
daemon_pid=""
echo "pose_cli_test: ok"
