#!/usr/bin/env bash
# neuropose simulate end to end: the built-in scene to EVT 3.0, EVT 2.0, CSV and AEDAT 4 with its truth
# (shapes as docs/simulate.md documents them, counts agreeing with `events info`, one seed one
# output); bad input gives exit 1 and one line; with ../shared/data, the FRESH spacecraft along its
# annotated poses (truth = the annotated keypoints) and the YCB mustard bottle through E-POSE's
# distorted DAVIS346.
# Usage: simulate_cli_test.sh NEUROPOSE SHARED_DATA_DIR
set -euo pipefail
cli=$1
data=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

field() { sed -n "s/^$1: \([0-9]*\).*/\1/p" "$2"; }

# The built-in scene: 1 s, stacks of 5 x 10 ms at stride 1 -> truth at 50, 60, ..., 1000 ms.
"$cli" simulate --out "$work/a.raw" --truth "$work/a.jsonl" >"$work/sim.txt"
events=$(field events "$work/sim.txt")
[[ $events -gt 10000 ]]
"$cli" events info "$work/a.raw" >"$work/info.txt"
grep -qx 'format: Prophesee RAW EVT 3.0 (evt3)' "$work/info.txt"
grep -qx 'resolution: 346x260' "$work/info.txt"
grep -qx "events: $events" "$work/info.txt"
grep -qx 'skipped: 0' "$work/info.txt"
[[ $(wc -l <"$work/a.jsonl") -eq 96 ]]
jq -e -s 'length == 96 and .[0].t_us == 50000 and .[95].t_us == 1000000 and
  all(.[]; (.R | length) == 3 and all(.R[]; length == 3) and (.t | length) == 3 and
    (.points2d | length) == 17 and all(.points2d[]; length == 2) and
    (.visible | length) == 17 and all(.visible[]; type == "boolean") and
    .start_t_us == .t_us - 50000)' "$work/a.jsonl" >/dev/null

# Same seed, same bytes; EVT 2.0 (--to) and CSV hold the same events.
"$cli" simulate --out "$work/again.raw" >/dev/null
cmp "$work/a.raw" "$work/again.raw"
"$cli" simulate --out "$work/b.raw" --to evt2 >/dev/null
"$cli" events info "$work/b.raw" | grep -x 'format: Prophesee RAW EVT 2.0 (evt2)' >/dev/null
"$cli" simulate --out "$work/c.csv" >/dev/null
"$cli" events convert "$work/a.raw" --to csv --out "$work/a.csv" >/dev/null
"$cli" events convert "$work/b.raw" --to csv --out "$work/b.csv" >/dev/null
cmp "$work/a.csv" "$work/c.csv"
cmp "$work/b.csv" "$work/c.csv"
# AEDAT 4, zstd-compressed, holds them too.
"$cli" simulate --out "$work/f.aedat4" --compression zstd >/dev/null
"$cli" events info "$work/f.aedat4" >"$work/info4.txt"
grep -qx 'format: iniVation AEDAT 4 (aedat4)' "$work/info4.txt"
grep -qx "events: $events" "$work/info4.txt"
"$cli" events convert "$work/f.aedat4" --to csv --out "$work/f.csv" >/dev/null
cmp "$work/f.csv" "$work/c.csv"
# Another seed, other threshold mismatch, other events; noisy adds shot noise.
"$cli" simulate --out "$work/d.raw" --seed 9 >/dev/null
! cmp -s "$work/a.raw" "$work/d.raw"
"$cli" simulate --out "$work/e.raw" --dvs-model noisy >"$work/noisy.txt"
[[ $(field noise_events "$work/noisy.txt") -gt 100000 ]]

# Bad input: exit 1, one line on stderr, no output left behind.
expect_fail() {
  local want=$1
  shift
  set +e
  "$cli" simulate "$@" >/dev/null 2>"$work/err.txt"
  local rc=$?
  set -e
  if [[ $rc -ne 1 ]] || ! grep -q -- "$want" "$work/err.txt"; then
    echo "simulate $*: exit $rc, stderr: $(cat "$work/err.txt"), wanted '$want'" >&2
    exit 1
  fi
  [[ $(grep -c . "$work/err.txt") -eq 1 ]] || [[ $want == "--out is required" ]]
}
expect_fail "--out is required"
expect_fail "cannot tell the output format" --out "$work/x.bin"
expect_fail "missing --landmarks, --trajectory, --camera" --out "$work/x.raw" --mesh m.obj
printf '{"width": 64, "height": 48, "K": [[50,0,32],[0,50,24],[0,0,1]]}\n' >"$work/cam.json"
printf '{"points3d": [[0,0,0]]}\n' >"$work/lm.json"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >"$work/tri.obj"
printf '{"t_us": 0, "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,5]}\n{"t_us": 0, "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,4]}\n' \
  >"$work/back.jsonl"
scene=(--mesh "$work/tri.obj" --landmarks "$work/lm.json" --camera "$work/cam.json")
expect_fail "back.jsonl: keyframe 1" --out "$work/x.raw" "${scene[@]}" --trajectory "$work/back.jsonl"
expect_fail "cannot read .*none.jsonl" --out "$work/x.raw" "${scene[@]}" --trajectory "$work/none.jsonl"
printf '{"width": 64, "height": 48, "K": [[50,0,32],[0,50,24],[0,0,1]], "dist": [1]}\n' >"$work/bad_cam.json"
printf '{"t_us": 0, "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,5]}\n{"t_us": 1000, "R": [[1,0,0],[0,1,0],[0,0,1]], "t": [0,0,4]}\n' \
  >"$work/ok.jsonl"
expect_fail "dist" --out "$work/x.raw" --mesh "$work/tri.obj" --landmarks "$work/lm.json" \
  --camera "$work/bad_cam.json" --trajectory "$work/ok.jsonl"
expect_fail "does not split" --out "$work/x.raw" --window-ms 1 --frames 3
expect_fail "dvs-model" --out "$work/x.raw" --dvs-model fancy
expect_fail "AEDAT 4 output only" --out "$work/x.raw" --compression zstd
expect_fail "unknown --compression" --out "$work/x.aedat4" --compression brotli
[[ ! -e $work/x.raw && ! -e $work/x.aedat4 ]]
# A small scene from files works.
"$cli" simulate --out "$work/tri.csv" --truth "$work/tri.jsonl" --window-ms 0.5 --frames 5 \
  "${scene[@]}" --trajectory "$work/ok.jsonl" >/dev/null
# Stacks of 5 x 100 us, stride 1, over 1 ms: ends at 500, 600, ..., 1000 us.
[[ $(wc -l <"$work/tri.jsonl") -eq 6 ]]

fresh=$data/fresh/satty-4-far.json
if [[ -f $fresh ]]; then
  # Camera and trajectory from the FRESH file: 800 x 720, five annotated poses 50 ms apart.
  jq '{width: 800, height: 720, K: .intrinsics}' "$fresh" >"$work/fresh_cam.json"
  jq -c '.annotations | to_entries[] | select(.key % 10 == 0 and .key <= 40) |
    {t_us: (.key / 10 * 50000), R: [.value.pose[0:3][] | .[0:3]], t: [.value.pose[0:3][] | .[3]]}' \
    "$fresh" >"$work/fresh_traj.jsonl"
  [[ $(wc -l <"$work/fresh_traj.jsonl") -eq 5 ]]
  "$cli" simulate --mesh "$fresh" --landmarks "$fresh" --camera "$work/fresh_cam.json" \
    --trajectory "$work/fresh_traj.jsonl" --stride 5 --out "$work/fresh.raw" \
    --truth "$work/fresh.jsonl" >"$work/fresh.txt"
  [[ $(field events "$work/fresh.txt") -gt 10000 ]]
  # Truth at 50, 100, 150, 200 ms: the annotated keypoints of frames 10, 20, 30, 40.
  jq -s --slurpfile f "$fresh" -e '
    [range(0; 4) as $k | [range(0; 18) as $i |
      ((.[$k].points2d[$i][0] - $f[0].annotations[($k + 1) * 10].keypoints[$i][0]) | fabs),
      ((.[$k].points2d[$i][1] - $f[0].annotations[($k + 1) * 10].keypoints[$i][1]) | fabs)]
    | max] | max < 0.01 and length == 4' "$work/fresh.jsonl" >/dev/null
else
  echo "note: $fresh absent, FRESH part skipped"
fi

mustard=$data/meshes/mustard_bottle.obj
if [[ -f $mustard ]]; then
  printf '{"width": 346, "height": 260, "K": [[292.52,0,172.61],[0,293.19,130.125],[0,0,1]],
    "dist": [-0.362, 0.115, 0.00096, 4.6e-6, 0.130]}\n' >"$work/davis.json"
  printf '{"points3d": [[0,0,0],[0.02,0.03,0.1]]}\n' >"$work/mustard_lm.json"
  printf '%s\n' \
    '{"t_us": 0, "R": [[1,0,0],[0,0,-1],[0,1,0]], "t": [-0.05, 0.0, 0.5]}' \
    '{"t_us": 100000, "R": [[0.866,0,0.5],[0.5,0,-0.866],[0,1,0]], "t": [0.05, 0.0, 0.45]}' \
    >"$work/mustard_traj.jsonl"
  "$cli" simulate --mesh "$mustard" --landmarks "$work/mustard_lm.json" --camera "$work/davis.json" \
    --trajectory "$work/mustard_traj.jsonl" --out "$work/mustard.csv" >"$work/mustard.txt"
  [[ $(field events "$work/mustard.txt") -gt 1000 ]]
else
  echo "note: $mustard absent, mustard part skipped"
fi
echo "simulate CLI: all checks passed"
