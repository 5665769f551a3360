#!/usr/bin/env bash
# Issue 19 items 3–4: the shipped servicer policies and the thesis' Monte Carlo tables.
#
#   bash results/paper001-servicer/policies.sh            # ~60 min on a 2-core machine
#
# Trains the policies models/policies/ ships besides servicer-baseline (multi-axis tumbling,
# random joint failures, navigation noise), then evaluates them: the baseline policy on the
# thesis' 500 baseline episodes and a target-radius sweep, the others on 100–200 episodes per
# scenario (a compute budget: servicer evaluation runs at ~3,000 episode steps/s here, so the
# thesis' 500 per scenario for everything would take hours; raise --episodes on any line). Finished runs and evaluations are kept
# (re-running resumes). Training goes to $RUNS; the files a policy needs are copied into
# models/policies/<name>/ with its evaluations (eval-*.json and figures).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
RUNS=${RUNS:-runs/paper001-servicer}
BIN=${FERROGYM_BIN:-target/release/ferrogym}
mkdir -p "$RUNS"

# name | total steps | env settings (the baseline: 600k steps; multi-axis and random failures
# get twice that, noise the same, so that with and without noise in training compare)
POLICIES=(
  "servicer-multi-axis|1200000|--set multi_axis=true"
  "servicer-random-failures|1200000|--set random_lock_probability=0.5"
  "servicer-noise|600000|--set joint_noise=0.01 --set ee_noise=0.01"
)

for row in "${POLICIES[@]}"; do
  IFS='|' read -r name steps extra <<<"$row"
  dir="$RUNS/$name"
  if [[ ! -f "$dir/summary.json" ]]; then
    echo "== train $name ($steps steps)"
    resume=()
    [[ -f "$dir/run.json" ]] && resume=(--resume)
    # shellcheck disable=SC2086 # $extra is a list of arguments
    "$BIN" train servicer-sync --num-envs 16 --seed 0 --total-steps "$steps" $extra --out "$dir" "${resume[@]}" --quiet
  fi
  dest=models/policies/$name
  mkdir -p "$dest"
  for f in run.json summary.json policy.json policy.safetensors episodes.csv learning_curve.png; do
    cp "$dir/$f" "$dest/"
  done
done

# The ablation without observation and reward normalisation (results/paper001-servicer/reproduce.sh
# trains it) is the one that reproduces the thesis' noise finding: ship it too.
# So is the one with a 0.1 s agent step, the most precise of them.
for pair in no-normalisation:servicer-raw-obs step0.1:servicer-fine-step; do
  src=$RUNS/${pair%%:*}
  dest=models/policies/${pair##*:}
  [[ -f $src/summary.json ]] || continue
  mkdir -p "$dest"
  for f in run.json summary.json policy.json policy.safetensors episodes.csv learning_curve.png; do
    cp "$src/$f" "$dest/"
  done
done

# eval NAME OUT EPISODES [eval arguments…]: skipped when OUT/eval.json exists; copies the JSON
# and figures into the policy's folder as eval-OUT.json and eval-OUT-*.png.
evaluate() {
  local name=$1 tag=$2 episodes=$3
  shift 3
  local out=$RUNS/eval-$name-$tag
  if [[ ! -f "$out/eval.json" ]]; then
    echo "== eval $name: $tag ($episodes episodes per scenario)"
    "$BIN" eval "models/policies/$name" --episodes "$episodes" "$@" --out "$out" >"$out.txt"
  fi
  local dest=models/policies/$name
  cp "$out/eval.json" "$dest/eval-$tag.json"
  cp "$out.txt" "$dest/eval-$tag.txt"
  for png in "$out"/*.png; do
    cp "$png" "$dest/eval-$tag-$(basename "$png")"
  done
}

# servicer-baseline: the 500 baseline episodes the thesis ran, with the tolerance sweep; its
# robustness scenarios at 200 episodes are eval-all.json and eval-noise.json (see its README);
# the radius sweep at 100 per radius.
evaluate servicer-baseline baseline500 500 --scenario baseline
evaluate servicer-baseline radius 100 --scenario radius-0.55 --scenario radius-0.6 --scenario large-target \
  --scenario radius-0.7 --scenario radius-0.8 --scenario radius-0.9 --scenario radius-1.0
# Multi-axis tumbling was the training condition: evaluate it and the major-axis baseline.
evaluate servicer-multi-axis both 200 --set multi_axis=false --scenario baseline --scenario multi-axis
# Random failures were a training condition only: evaluate without them, then per locked joint.
LOCKED=()
for j in 1 2 3 4 5 6 7; do LOCKED+=(--scenario "locked-joint-$j"); done
evaluate servicer-random-failures locked 100 --set random_lock_probability=0 --scenario baseline "${LOCKED[@]}"
# Noise by kind and level, for the baseline policy (observations normalised) and the one trained
# on raw observations.
NOISE=(--scenario joint-noise-low --scenario joint-noise-mid --scenario joint-noise-high
       --scenario ee-noise-low --scenario ee-noise-mid --scenario ee-noise-high)
if [[ -d models/policies/servicer-raw-obs ]]; then
  evaluate servicer-raw-obs noise 100 --scenario baseline "${NOISE[@]}"
fi
if [[ -d models/policies/servicer-fine-step ]]; then
  evaluate servicer-fine-step baseline200 200 --scenario baseline
fi
# Noise was a training condition: evaluate from a config without it, then with each kind.
evaluate servicer-noise noise 100 --set joint_noise=0 --set ee_noise=0 --scenario baseline --scenario nav-noise \
  --scenario joint-noise-mid --scenario ee-noise-mid

# The figures are committed: palette-encode them (~15× smaller, same look).
.venv/bin/python scripts/shrink_png.py models/policies/servicer-*
