#!/usr/bin/env bash
# Copies what results/paper000-capsule keeps from a runs folder of reproduce.sh (default runs/014):
# each schedule's schedule.json and schedule_reward.png, every milestone's eval.json and heatmap
# (and all the guided milestones' heatmaps side by side, heatmaps.png), the final guided policy
# (run.json, policy.json, policy.safetensors) and the tracked paths.
#
#   bash results/paper000-capsule/keep.sh [RUNS_DIR]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
OUT="${1:-$ROOT/runs/014}"
KEEP="$ROOT/results/paper000-capsule"
# shellcheck source=tools/capsule_keep_schedule.sh
source "$ROOT/tools/capsule_keep_schedule.sh"
for s in guided adaptation; do
  [ -f "$OUT/$s/schedule.json" ] || continue
  keep_schedule "$OUT/$s" "$KEEP/$s"
done
FINAL="$OUT/guided/17-stomach-5-extra"
if [ -f "$FINAL/policy.json" ]; then
  mkdir -p "$KEEP/guided/policy"
  cp "$FINAL/run.json" "$FINAL/policy.json" "$FINAL/policy.safetensors" "$KEEP/guided/policy/"
fi
for t in "$OUT"/track-*/; do
  [ -f "$t/track.json" ] || continue
  mkdir -p "$KEEP/$(basename "$t")"
  cp "$t"/track.json "$t"/track.csv "$t"/*.png "$KEEP/$(basename "$t")/"
done
"$ROOT/.venv/bin/python" "$ROOT/tools/capsule_heatmap_montage.py" "$KEEP/guided/milestones" "$KEEP/guided/heatmaps.png"
"$ROOT/.venv/bin/python" "$ROOT/scripts/shrink_png.py" $(find "$KEEP" -name '*.png')
echo "kept in $KEEP"
