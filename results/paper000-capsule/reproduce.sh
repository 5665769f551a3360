#!/usr/bin/env bash
# Reproduces results/paper000-capsule (issue 14, paper 000): the guided training protocol
# (schedules/000-guided.toml, 36 simulated hours) with PPO at a constant learning rate, its
# milestone heatmaps (Fig. 5 b-h), the adaptation to the 12 unseen stomachs with Hall
# localisation (schedules/000-adaptation.toml, Fig. 10), and the final policy steered along the
# user-defined paths in paths/ (Figs 8-9).
#
#   bash results/paper000-capsule/reproduce.sh [RUNS_DIR]        (default runs/014)
#
# About 25 min of training on this 2-core VM (648,000 + 216,000 env steps at ~700 steps/s, plus
# the milestone evaluations). Rerunning continues: finished stages are kept.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/014}"
KEEP="$ROOT/results/paper000-capsule"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
"$B" train capsule-track --schedule schedules/000-guided.toml --set tissue_friction=dry --hp anneal_lr=false --out "$OUT/guided" --resume --quiet
FINAL="$OUT/guided/17-stomach-5-extra"
"$B" train capsule-track --schedule schedules/000-adaptation.toml --set tissue_friction=dry --init-from "$FINAL" --hp anneal_lr=false \
  --out "$OUT/adaptation" --resume --quiet
for p in square figure-eight; do
  "$B" track "$FINAL" --path "$KEEP/paths/$p.txt" --out "$OUT/track-$p"
done
bash "$KEEP/keep.sh" "$OUT"
