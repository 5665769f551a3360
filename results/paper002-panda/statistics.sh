#!/usr/bin/env bash
# Reproduces issue 36's decisions of paper 002's claims with statistics:
# - task1-power (studies/036-task1-power.toml): Task 1, PPO2 and ACKTR, GC and no GC, 30
#   sessions per cell on the paper's dynamics. Its first sessions are fig4-paper's Task 1
#   sessions (the same cells and seeds), copied from this folder, so only the rest train;
# - fig3-grid (studies/036-fig3-ppo2-grid.toml): Fig. 3b reduced, PPO2's 16 permutations × 5
#   sessions × 10^5 steps, GC and no GC.
#
#   bash results/paper002-panda/statistics.sh [RUNS_DIR]     (default runs/paper002-panda)
#
# One training at a time (2 cores): about 6 h for task1-power and 2.5 h for fig3-grid on the
# 2-core VM (budgets in the two study files). Resumable: run it again and it continues. The last
# step keeps the finished sessions' small files here and redraws both reports (keep.sh).
set -euo pipefail
shopt -s nullglob
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
OUT="${1:-runs/paper002-panda}"
KEEP="$ROOT/results/paper002-panda"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
mkdir -p "$OUT/task1-power" "$OUT/fig3-grid"
# The studies run from a copy of the binary, so a rebuild while they run (hours) does not change
# the program that trains their later sessions.
cp "$ROOT/target/release/ferrogym" "$OUT/ferrogym"
B="$OUT/ferrogym"
# Sessions kept in this folder are finished: copy those the runs folder lacks (a fresh machine
# has no runs folder), so that only the rest train. task1-power's first sessions may also come
# from fig4-paper's Task 1 sessions (the same cells and seeds).
seed() { # FROM_CELL_DIR DEST_CELL_DIR
  [ -d "$1" ] || return 0
  mkdir -p "$2"
  for s in "$1"/session-*/; do
    dest="$2/$(basename "$s")"
    [ -e "$dest" ] || { mkdir -p "$dest" && cp "$s"/* "$dest/"; }
  done
}
for cell in task1-ppo2-nogc task1-ppo2-gc task1-acktr-nogc task1-acktr-gc; do
  seed "$KEEP/task1-power/$cell" "$OUT/task1-power/$cell"
  seed "$KEEP/fig4-paper/$cell" "$OUT/task1-power/$cell"
done
for c in "$KEEP/fig3-grid"/*/; do
  seed "$c" "$OUT/fig3-grid/$(basename "$c")"
done
"$B" study studies/036-task1-power.toml --out "$OUT/task1-power" --only ppo2
# The grid (2.5 h) before ACKTR's sessions (4–5 h): it completes part 4 sooner.
"$B" study studies/036-fig3-ppo2-grid.toml --out "$OUT/fig3-grid"
"$B" study studies/036-task1-power.toml --out "$OUT/task1-power"
bash "$KEEP/keep.sh" "$OUT"
