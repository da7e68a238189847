#!/usr/bin/env bash
# `neuropose eval pipeline` on the shipped models: the table, JSON and plot it promises, the
# comparison models on the very same stacks (a model compared with itself must give identical
# figures; MODEL-relu, when shipped, joins by default as the ReLU network), and clear errors
# for unknown models and for a model whose reference data is not where it says.
#   eval_pipeline_cli_test.sh NEUROPOSE MODELS_DIR [SHARED_DATA_DIR]
set -euo pipefail
readonly cli="$1" models="$2" shared="${3:-}"
# shellcheck source=cli_test_lib.sh
source "$(dirname "$0")/cli_test_lib.sh"

run() { "$cli" eval pipeline --models-dir "$models" --sequences 1 --stride 10 "$@"; }

run --model builtin --compare builtin --json "$work/self.json" --plot "$work/self.png" \
  >"$work/self.txt" 2>"$work/err" || fail "eval pipeline: $(cat "$work/err")"
grep -q "SPose builtin + NeuroPnP (cpu)" "$work/self.txt" || fail "$(cat "$work/self.txt")"
[ -s "$work/self.png" ] || fail "no plot"
jq -e '.stacks > 0 and (.models | length) == 2 and
  ([.models[].solvers[].solver] == ["cpu", "opencv-epnp", "cpu", "opencv-epnp"]) and
  (.models[0].landmark_error_px == .models[1].landmark_error_px) and
  (.models[0].solvers[0].rotation_deg == .models[1].solvers[0].rotation_deg) and
  (.models[0].landmark_error_px.mean > 0) and .models[0].neuron == "iaf"' \
  "$work/self.json" >/dev/null || fail "unexpected report: $(head -c 800 "$work/self.json")"

# --poses: one CSV row per solved stack and solver, whose errors are the report's; --seed draws
# other sequences; two outputs naming one file are refused before anything is written.
run --model builtin --compare "" --json "$work/poses.json" --poses "$work/poses.csv" \
  >/dev/null 2>"$work/err" || fail "eval pipeline --poses: $(cat "$work/err")"
head -1 "$work/poses.csv" | grep -q "^model,solver,sequence,stack,rotation_deg,.*,confidence," ||
  fail "poses header: $(head -1 "$work/poses.csv")"
solved=$(jq '[.models[0].solvers[].solved] | add' "$work/poses.json")
[ "$(($(wc -l <"$work/poses.csv") - 1))" -eq "$solved" ] ||
  fail "$(wc -l <"$work/poses.csv") lines for $solved solved stacks"
csv_mean=$(awk -F, '$2 == "cpu" { s += $5; n++ } END { printf "%.3f", n ? s / n : -1 }' \
  "$work/poses.csv")
json_mean=$(jq -r '.models[0].solvers[0].rotation_deg.mean * 1000 | round / 1000 | tostring' \
  "$work/poses.json")
awk -v a="$csv_mean" -v b="$json_mean" 'BEGIN { exit !((a - b) ^ 2 < 1e-4) }' ||
  fail "the CSV's mean rotation $csv_mean, the report's $json_mean"
awk -F, 'NR > 1 && ($8 < 0 || $8 > 1 || $11 < 4 || $12 > $11) { bad = 1 } END { exit bad }' \
  "$work/poses.csv" || fail "a row out of range: $(head -3 "$work/poses.csv")"
run --model builtin --compare "" --methods opencv-epnp --seed 1 --json "$work/seed1.json" \
  >/dev/null 2>"$work/err" || fail "eval pipeline --seed 1: $(cat "$work/err")"
[ "$(jq -c '.models[0].solvers[0].rotation_deg' "$work/seed1.json")" != \
  "$(jq -c '.models[0].solvers[1].rotation_deg' "$work/poses.json")" ] ||
  fail "--seed 1 drew the same sequences"
expect_exit 1 run --model builtin --json "$work/same" --poses "$work/same"
grep -q -- "--poses.*--json\|--json.*--poses" "$work/err" || fail "$(cat "$work/err")"
[ ! -e "$work/same" ] || fail "a refused run wrote its output"

# The sequences come from the model's envelope, named in the report; a model that records none
# gets its object's default. An unknown envelope names the known ones.
grep -q "^envelope any-attitude: .*(the model's own)" "$work/self.txt" ||
  fail "no envelope line: $(head -3 "$work/self.txt")"
jq -e '.envelope == "any-attitude" and .model_envelope == "any-attitude" and
  .symmetry == "none" and
  (.models[0].solvers[0].symmetric_rotation_deg == .models[0].solvers[0].rotation_deg)' \
  "$work/self.json" >/dev/null || fail "envelope report: $(jq -c '{envelope, symmetry}' "$work/self.json")"
mkdir "$work/no-envelope"
cp "$models/builtin/weights.bin" "$models/builtin/check.json" "$work/no-envelope/"
jq 'del(.metadata.envelope)' "$models/builtin/model.json" >"$work/no-envelope/model.json"
run --model "$work/no-envelope" --compare "" --methods opencv-epnp >"$work/old.txt" 2>"$work/err" ||
  fail "a model without an envelope: $(cat "$work/err")"
grep -q "^envelope any-attitude: .*(the model records none)" "$work/old.txt" ||
  fail "$(head -3 "$work/old.txt")"
jq '.metadata.envelope.description = 5' "$models/builtin/model.json" >"$work/no-envelope/model.json"
expect_exit 1 run --model "$work/no-envelope"
grep -q '"description" must be a string' "$work/err" || fail "$(cat "$work/err")"
expect_exit 1 run --model builtin --envelope upright
grep -q "no envelope 'upright' (any-attitude)" "$work/err" || fail "$(cat "$work/err")"

if [ -f "$models/builtin-relu/model.json" ]; then
  run --model builtin --json "$work/relu.json" >/dev/null 2>"$work/err" ||
    fail "eval pipeline with the ReLU model: $(cat "$work/err")"
  jq -e '(.models | length) == 2 and .models[1].model == "builtin-relu" and
    .models[1].neuron == "relu" and .models[1].landmark_error_px.mean > 0' \
    "$work/relu.json" >/dev/null || fail "no ReLU row: $(head -c 800 "$work/relu.json")"
fi

# Without an occlusion no stack is hidden, not even one spanning the middle of a sequence.
run --model builtin --compare "" --methods opencv-epnp --stride 3 --json "$work/whole.json" \
  >/dev/null 2>"$work/err" || fail "eval pipeline --stride 3: $(cat "$work/err")"
jq -e '.occluded_stacks == 0 and .stacks >= 8' "$work/whole.json" >/dev/null ||
  fail "stacks hidden without an occlusion: $(jq -c '{stacks, occluded_stacks}' "$work/whole.json")"
# An occlusion mid-sequence: the hidden stacks are counted apart, and each tracked solver (and
# only those) has one re-acquisition figure per sequence.
run --model builtin --compare "" --methods opencv-epnp --sequence_ms 600 --track \
  --occlusion_ms 200 --json "$work/occluded.json" >"$work/occluded.txt" 2>"$work/err" ||
  fail "eval pipeline --occlusion_ms: $(cat "$work/err")"
grep -q "After a 200 ms occlusion" "$work/occluded.txt" || fail "$(cat "$work/occluded.txt")"
jq -e '.occlusion_us == 200000 and .occluded_stacks > 0 and
  ([.models[0].solvers[].solver] == ["opencv-epnp", "opencv-epnp+track"]) and
  (.models[0].solvers[0].reacquired_after | length) == 0 and
  (.models[0].solvers[1].reacquired_after | length) == 1 and
  (.models[0].solvers[1].answered_after | length) == 1 and
  .models[0].solvers[1].answered_after[0] >= 1' "$work/occluded.json" >/dev/null ||
  fail "occlusion report: $(jq -c '{occlusion_us, occluded_stacks, s: .models[0].solvers}' \
    "$work/occluded.json" | head -c 800)"
expect_exit 1 run --model builtin --occlusion_ms 100
grep -q "needs --track" "$work/err" || fail "$(cat "$work/err")"
expect_exit 1 run --model builtin --track --sequence_ms 300 --occlusion_ms 200

expect_exit 1 run --model builtin --compare no-such-model
grep -q "no model 'no-such-model'" "$work/err" || fail "$(cat "$work/err")"
[ "$(wc -l <"$work/err")" -eq 1 ] || fail "expected one line: $(cat "$work/err")"
if [ -f "$models/fresh/model.json" ]; then
  expect_exit 1 run --model fresh --dataset "$work/absent.json"
  grep -q "absent.json.*--dataset" "$work/err" || fail "$(cat "$work/err")"
  fresh_file="$shared/fresh/satty-4-far.json"
  if [ -n "$shared" ] && [ -f "$fresh_file" ]; then
    # Models of different objects cannot share stacks.
    expect_exit 1 run --model builtin --compare fresh --dataset "$fresh_file"
    # The shipped FRESH model still gives poses on a held-out FRESH-like sequence (the seeds are
    # fixed, so this is deterministic; the bound is loose: a regression guard, not the figure).
    run --model fresh --dataset "$fresh_file" --json "$work/fresh.json" >/dev/null 2>"$work/err" ||
      fail "eval pipeline --model fresh: $(cat "$work/err")"
    jq -e '.models[0].solvers[0].solved == .stacks and
      .models[0].solvers[0].rotation_deg.median < 15 and
      .models[0].solvers[0].relative_translation.median < 0.1' "$work/fresh.json" >/dev/null ||
      fail "fresh model: $(jq -c '.models[0].solvers' "$work/fresh.json")"
  else
    echo "eval_pipeline_cli_test: FRESH data absent, its accuracy check skipped"
  fi
fi
mustard_file="$shared/meshes/mustard_bottle.obj"
if [ -f "$models/mustard/model.json" ] && [ -n "$shared" ] && [ -f "$mustard_file" ]; then
  # The bottle is symmetric: its report adds the errors up to the symmetry, which can only be
  # smaller, and is drawn from the model's own envelope unless told otherwise.
  run --model mustard --dataset "$mustard_file" --compare "" --json "$work/mustard.json" \
    >"$work/mustard.txt" 2>"$work/err" || fail "eval pipeline --model mustard: $(cat "$work/err")"
  grep -q "^envelope epose-like: .*(the model's own)" "$work/mustard.txt" ||
    fail "$(head -3 "$work/mustard.txt")"
  grep -q "rot. up to sym." "$work/mustard.txt" || fail "$(cat "$work/mustard.txt")"
  jq -e '.symmetry == "discrete" and .model_envelope == "epose-like" and
    ([.models[0].solvers[] | .symmetric_rotation_deg.mean <= .rotation_deg.mean + 1e-9] | all)' \
    "$work/mustard.json" >/dev/null || fail "mustard: $(jq -c '.models[0].solvers' "$work/mustard.json")"
  run --model mustard --dataset "$mustard_file" --compare "" --envelope any-attitude \
    >"$work/outside.txt" 2>"$work/err" || fail "--envelope any-attitude: $(cat "$work/err")"
  grep -q "^envelope any-attitude: .*OUTSIDE the model's envelope, epose-like" "$work/outside.txt" ||
    fail "$(head -3 "$work/outside.txt")"
else
  echo "eval_pipeline_cli_test: mustard data absent, its envelope check skipped"
fi
echo "eval_pipeline_cli_test: ok"
