#!/usr/bin/env bash
# Issue 33 part 2: a lower bound, per floor and motion type, on the mean error any controller
# under the 0.5 A/s slew limit can track capsule-track-v1's motions to, on the yardstick's model
# of the floor (examples/capsule_tracking_bound.rs writes each motion's statics along its
# desired path; tools/capsule_tracking_bound.py solves one linear programme per motion).
#
#   bash results/paper000-capsule/tracking-bound.sh [MOTIONS_PER_FLOOR]   (default 60)
#
# Writes results/paper000-capsule/tracking-bound/bound.md. About 20 min on the 2-core VM at the
# default (3 motion types × 6 floors × 60 motions × 3 controller classes, then one constraint at
# a time on combined motions, the folds at half height, the drag tripled, and the open-loop
# check; 0.05–1 s per programme).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
N="${1:-60}"
cargo build --release --quiet --example capsule_tracking_bound
OUT="results/paper000-capsule/tracking-bound"
mkdir -p "$OUT"
DATA="$(mktemp -d)"
trap 'rm -rf "$DATA"' EXIT
for m in translation rotation combined; do
  target/release/examples/capsule_tracking_bound "$m" "$N" >"$DATA/$m.jsonl"
  target/release/examples/capsule_tracking_bound "$m" "$N" 0.5 >"$DATA/$m-folds-0.5.jsonl"
done
B=(.venv/bin/python tools/capsule_tracking_bound.py)
{
  echo "# How closely the slew limit lets any controller track capsule-track-v1's motions"
  echo
  echo "\`bash results/paper000-capsule/tracking-bound.sh $N\`: $N motions per floor and motion type, drawn as v1 draws them (seed 33);"
  echo "one linear programme per motion (tools/capsule_tracking_bound.py, whose docstring lists the model, its relaxations and its approximations)."
  echo "Each cell is the smallest mean horizontal distance from the desired path, over the motion's steps, that currents within 5 A changing at most 0.1 A per 0.2 s step can hold the capsule to, knowing the whole motion ahead."
  echo "A motion is counted over the criterion when its bound exceeds 3 mm or no currents keep its constraints (infeasible)."
  for class in "any|" "weight|--max-lift 0" "yardstick|--max-lift 0 --field-min 5e-4 --sliding"; do
    name="${class%%|*}"
    opts="${class#*|}"
    echo
    case "$name" in
      any) echo "## Any controller (the bound): lifting up to 95 % of the weight, friction anywhere in its cone, a field of 0.1 mT or more within 0.1 rad of the desired axis" ;;
      weight) echo "## Controllers that leave the weight on the floor (\`--max-lift 0\`): no upward coil force, otherwise as above" ;;
      yardstick) echo "## The yardstick's class (\`--max-lift 0 --field-min 5e-4 --sliding\`): no lift, a field of 0.5 mT or more, friction against the desired axial motion (the sliding model, not a relaxation)" ;;
    esac
    echo
    first=1
    for m in translation rotation combined; do
      # shellcheck disable=SC2086
      if [ "$first" = 1 ]; then
        "${B[@]}" "$DATA/$m.jsonl" $opts
        first=0
      else
        "${B[@]}" "$DATA/$m.jsonl" $opts | tail -n +3
      fi
    done
  done
  echo
  echo "## Combined motions, one of the yardstick's constraints at a time (the weight on the floor)"
  for opts in "--max-lift 0 --field-min 5e-4" "--max-lift 0 --sliding" "--field-min 5e-4 --sliding"; do
    echo
    echo "\`$opts\`:"
    echo
    # shellcheck disable=SC2086
    "${B[@]}" "$DATA/combined.jsonl" $opts
  done
  echo
  echo "## Folds at half of v1's height (\`fold_scale = 0.5\`), the yardstick's class"
  echo
  "${B[@]}" "$DATA/translation-folds-0.5.jsonl" --max-lift 0 --field-min 5e-4 --sliding
  "${B[@]}" "$DATA/combined-folds-0.5.jsonl" --max-lift 0 --field-min 5e-4 --sliding | tail -n +3
  echo
  echo "## The drag three times the model's (\`--drag-scale 3\`; the yardstick measured the model two to three times too fast mid-motion), any controller"
  echo
  "${B[@]}" "$DATA/translation.jsonl" --drag-scale 3
  "${B[@]}" "$DATA/combined.jsonl" --drag-scale 3 | tail -n +3
  echo
  echo "## The bound's currents played open loop on MuJoCo (translations, any controller)"
  echo
  echo "Medians over the motions of the mean distance from the path, as the programme planned it and as the env's physics copy gives it (examples/capsule_tracking_bound.rs \`play\`)."
  echo
  "${B[@]}" "$DATA/translation.jsonl" --solutions "$DATA/translation.solutions.jsonl" >/dev/null
  target/release/examples/capsule_tracking_bound play "$DATA/translation.jsonl" "$DATA/translation.solutions.jsonl"
} >"$OUT/bound.md"
echo "wrote $OUT/bound.md"
cat "$OUT/bound.md"
