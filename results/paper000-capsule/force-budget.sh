#!/usr/bin/env bash
# Issue 33 part 2: what capsule-track-v1's floors ask of the coils' force against what the
# 0.5 A/s slew limit lets them give (examples/capsule_force_budget.rs), and how the yardstick's
# error moves with the slew limit and the folds' height (examples/capsule_mpc.rs, the
# controller of `--policy mpc`, 10 single-env episodes seeded 0–9 per row).
#
#   bash results/paper000-capsule/force-budget.sh       (BUDGET_ONLY=1: budget.md alone, seconds)
#
# Writes results/paper000-capsule/force-budget/{budget.md,sensitivity.md}. About 20 min on the
# 2-core VM (47 rows of the yardstick at ≈ 23 s each; the budget itself takes seconds).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet --example capsule_force_budget --example capsule_mpc
E="$ROOT/target/release/examples"
OUT="results/paper000-capsule/force-budget"
mkdir -p "$OUT"
{
  echo "# The coils' force budget on capsule-track-v1's floors"
  echo
  echo "\`bash results/paper000-capsule/force-budget.sh\` (examples/capsule_force_budget.rs, 300 paths per floor)."
  echo
  echo "## Translations, v1's folds, 0.5 A/s"
  echo
  "$E/capsule_force_budget" translation 300
  echo
  echo "## Rotations held in place, v1's folds, 0.5 A/s"
  echo
  "$E/capsule_force_budget" rotation 300
  for fs in 0.75 0.5 0.25; do
    echo
    echo "## Translations, folds at $fs of v1's, 0.5 A/s"
    echo
    "$E/capsule_force_budget" translation 300 0.5 "$fs"
  done
} >"$OUT/budget.md"
echo "wrote $OUT/budget.md"
[ -z "${BUDGET_ONLY:-}" ] || exit 0
# One row of the yardstick: FLOOR MOTION SLEW_A_S FOLD_SCALE.
row() {
  local line
  line="$("$E/capsule_mpc" "$1" "$2" 10 env.slew_rate_a_s="$3" env.fold_scale="$4" 2>&1 | tail -1)"
  # "FLOOR MOTION: last N motions: A mm / B rad along them, C mm / D rad at their ends"
  echo "$line" | sed -E "s#^([^ ]+) ([^:]+): last ([0-9]+) motions: ([0-9.]+) mm / ([0-9.]+) rad along them, ([0-9.]+) mm / ([0-9.]+) rad at their ends#| \1 | \2 | $3 | $4 | \3 | \4 mm / \5 rad | \6 mm / \7 rad |#"
}
{
  echo "# The yardstick against the slew limit and the folds' height"
  echo
  echo "\`bash results/paper000-capsule/force-budget.sh\`: examples/capsule_mpc.rs (the \`--policy mpc\` controller, checked on the physics copy), 10 single-env episodes seeded 0–9 per row, the last 100 motions (fewer where the episodes hold fewer). The paper's limit is 0.5 A/s; fold scale 1 is v1's floor."
  echo
  echo "| floor | motion | slew limit (A/s) | fold scale | motions | mean along motions | at their ends |"
  echo "|---|---|---|---|---|---|---|"
  for f in train-0 train-1 train-2 train-3 train-4; do
    for s in 0.5 1 2 5; do row "$f" translation "$s" 1; done
    for fs in 0.25 0; do row "$f" translation 0.5 "$fs"; done
    row "$f" translation 5 0.25
  done
  for f in glass-box train-0 train-1 train-2 train-3 train-4; do
    for s in 0.5 2; do row "$f" rotation "$s" 1; done
  done
} >"$OUT/sensitivity.md"
echo "wrote $OUT/sensitivity.md"
cat "$OUT/sensitivity.md"
