#!/usr/bin/env bash
# The guided schedule (schedules/000-guided.toml, 36 simulated h) with PPO once per env variant
# of the modelling review, beside the committed v0 run (guided/: dry floors, commanded
# currents):
#   wet-currents  tissue_friction = wet (the default since the review), action_mode = currents
#   wet-slew      tissue_friction = wet, action_mode = slew (each current's change per step)
# Keeps each variant's schedule.json, schedule_reward.png and milestone eval.json + heatmap in
# results/paper000-capsule/variants/NAME/, and prints the last milestone's errors of each.
#
#   bash results/paper000-capsule/variants.sh [RUNS_DIR] [NAME...]     (default runs/014-variants, both)
#
# About 20 min per variant on this 2-core VM; rerunning continues (finished stages are kept).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/014-variants}"
shift || true
NAMES=("$@")
[ ${#NAMES[@]} -gt 0 ] || NAMES=(wet-currents wet-slew)
KEEP="$ROOT/results/paper000-capsule/variants"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
# shellcheck source=tools/capsule_keep_schedule.sh
source "$ROOT/tools/capsule_keep_schedule.sh"
for name in "${NAMES[@]}"; do
  case "$name" in
    wet-currents) sets=(--set tissue_friction=wet --set action_mode=currents) ;;
    wet-slew) sets=(--set tissue_friction=wet --set action_mode=slew) ;;
    *) echo "unknown variant $name (wet-currents, wet-slew)" >&2; exit 2 ;;
  esac
  "$B" train capsule-track --schedule schedules/000-guided.toml "${sets[@]}" --hp anneal_lr=false \
    --out "$OUT/$name" --resume --quiet
  keep_schedule "$OUT/$name" "$KEEP/$name"
  "$ROOT/.venv/bin/python" "$ROOT/scripts/shrink_png.py" $(find "$KEEP/$name" -name '*.png')
done
for name in "${NAMES[@]}"; do
  "$ROOT/.venv/bin/python" - "$KEEP/$name" <<'EOF'
import json, pathlib, sys
d = pathlib.Path(sys.argv[1])
last = sorted((d / "milestones").iterdir())[-1] / "eval.json"
s = json.loads(last.read_text())["scenarios"][0]
m = s["metrics"]
print(f"{d.name} after {last.parent.name}: return {s['summary']['mean_return']:.0f}, "
      f"{m['translational_error_mm']:.1f} mm, {m['orientational_error_rad']:.3f} rad over the last {m['last_motions']} motions")
EOF
done
