#!/usr/bin/env bash
# Copies what results/paper002-panda keeps from a runs folder of reproduce.sh (default
# runs/paper002-panda): per finished session run.json,
# summary.json, episodes.csv and policy.json (enough for `ferrogym study FILE --out
# results/paper002-panda/STUDY --report-only` to redraw the tables and figures, and for a later
# `ferrogym study` into a copy of it to keep those sessions instead of retraining them); the
# weights of the sessions the behaviour analysis selected; the behaviour reports and figures. It
# then redraws each study's report and figures from the kept sessions.
#
#   bash results/paper002-panda/keep.sh [RUNS_DIR]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
OUT="${1:-$ROOT/runs/paper002-panda}"
KEEP="$ROOT/results/paper002-panda"
STUDIES="fig4-paper fig4-robosuite task1-power fig3-grid"
# The study file behind each folder.
study_file() {
  case "$1" in
    task1-power) echo studies/036-task1-power.toml ;;
    fig3-grid) echo studies/036-fig3-ppo2-grid.toml ;;
    *) echo "studies/002-$1.toml" ;;
  esac
}
for study in $STUDIES; do
  [ -d "$OUT/$study" ] || continue
  mkdir -p "$KEEP/$study"
  for s in "$OUT/$study"/*/session-*/; do
    [ -f "$s/policy.json" ] || continue          # finished sessions only
    rel="${s#"$OUT/$study/"}"
    mkdir -p "$KEEP/$study/$rel"
    cp "$s"/run.json "$s"/summary.json "$s"/episodes.csv "$s"/policy.json "$KEEP/$study/$rel"
  done
  for c in "$OUT/$study"/*/; do
    if [ -f "$c/study-cell.json" ]; then
      mkdir -p "$KEEP/$study/$(basename "$c")"
      cp "$c/study-cell.json" "$KEEP/$study/$(basename "$c")/"
    fi
  done
done
# The reports are redrawn from what was kept (not copied from the runs folder, whose report may
# predate the sessions that finished since), so that `study --report-only` on this folder gives
# them again.
B="${FERROGYM_BIN:-$ROOT/target/release/ferrogym}"
for study in $STUDIES; do
  [ -d "$KEEP/$study" ] || continue
  (cd "$ROOT" && "$B" study "$(study_file "$study")" --out "$KEEP/$study" --report-only)
  "$ROOT/.venv/bin/python" "$ROOT/scripts/shrink_png.py" "$KEEP/$study"/*.png
done
if [ -d "$OUT/behaviour" ]; then
  for b in "$OUT/behaviour"/*/; do
    name="$(basename "$b")"
    mkdir -p "$KEEP/behaviour/$name"
    cp "$b"/behaviour.json "$b"/*.png "$KEEP/behaviour/$name/"
    # The selected session's weights, so that the analysis can be rerun from results/.
    sel="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["selected"]["path"])' "$b/behaviour.json")"
    rel="${sel#"$OUT/"}"
    if [ -f "$sel/policy.safetensors" ] && [ -d "$KEEP/$rel" ]; then cp "$sel/policy.safetensors" "$KEEP/$rel/"; fi
  done
fi
echo "kept in $KEEP"
