#!/usr/bin/env bash
# Reproduces results/paper002-panda (issue 20): paper 002's Fig. 4 on the authors' simulator
# (studies/002-fig4-paper.toml), its Task 1 cells on robosuite 1.5.2's Panda
# (studies/002-fig4-robosuite.toml), and the section 5.3 behaviour analysis of each cell.
#
#   bash results/paper002-panda/reproduce.sh [RUNS_DIR]        (default runs/paper002-panda)
#
# One training at a time (2 cores): about 8 h on this 2-core VM without a GPU (budget in this
# folder's README). Rerunning continues where it stopped: finished sessions are kept, started ones
# resume from their checkpoint. The last step copies what results/ keeps (the reports and figures,
# and per session run.json, summary.json, episodes.csv and policy.json; the weights only of the
# sessions the behaviour analysis selected) into this folder, so that
# `ferrogym study FILE --out results/paper002-panda/NAME --report-only` redraws the committed
# tables from the committed data.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/paper002-panda}"
KEEP="$ROOT/results/paper002-panda"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
# PPO2 cells first (about 2 h for both studies), then ACKTR (about 6 h).
"$B" study studies/002-fig4-paper.toml --out "$OUT/fig4-paper" --only ppo2
"$B" study studies/002-fig4-robosuite.toml --out "$OUT/fig4-robosuite" --only ppo2
"$B" study studies/002-fig4-robosuite.toml --out "$OUT/fig4-robosuite"
"$B" study studies/002-fig4-paper.toml --out "$OUT/fig4-paper"
# Section 5.3: the first session of each cell whose trained policy obtains ≥ 5.5×10^4 (the paper's "5.5×10^5" exceeds the
# 65,000 maximum of an episode; see README), 10 episodes, joint-angle and torque histograms.
# A cell analysed before (here or in this folder) is kept; a cell whose sessions' weights are
# not here (sessions copied from this folder, which keeps only the selected sessions' weights) is
# skipped with a message.
for study in fig4-paper fig4-robosuite; do
  for cell in "$OUT/$study"/*/; do
    cell="$(basename "$cell")"
    name="$study-$cell"
    if [ -f "$OUT/behaviour/$name/behaviour.json" ] || [ -f "$KEEP/behaviour/$name/behaviour.json" ]; then
      echo "behaviour $name: analysed before, kept"
      continue
    fi
    if compgen -G "$OUT/$study/$cell/session-*/policy.json" > /dev/null \
      && ! find "$OUT/$study/$cell" -path '*/session-*/policy.json' -printf '%h\n' \
        | while read -r s; do [ -f "$s/policy.safetensors" ] || exit 1; done; then
      echo "behaviour $name: skipped, some sessions' weights are not in $OUT (retrain the cell to analyse it)"
      continue
    fi
    "$B" behaviour "$OUT/$study/$cell" --threshold 55000 --episodes 10 --out "$OUT/behaviour/$name"
  done
done
bash "$KEEP/keep.sh" "$OUT"
