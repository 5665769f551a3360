#!/usr/bin/env bash
# Issue 33 part 2: the receding-horizon controller on the tracking bound's linear programme
# (examples/capsule_lp_mpc.rs) over every floor and motion type of the yardstick's table,
# 10 single-env episodes seeded 0–9 per cell (the last 100 motions), beside the yardstick's
# example (examples/capsule_mpc.rs, the `--policy mpc` controller) on the same seeds.
#
#   bash results/paper000-capsule/lp-mpc.sh
#
# Writes results/paper000-capsule/lp-mpc/table.md. About 30 min on the 2-core VM (36 rows of
# 30–45 s).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet --example capsule_lp_mpc --example capsule_mpc
E="$ROOT/target/release/examples"
OUT="results/paper000-capsule/lp-mpc"
mkdir -p "$OUT"
# "FLOOR MOTION: last N motions: A mm / B rad along them, C mm / D rad at their ends …" → "A mm / B rad | C mm / D rad"
cells() { sed -E 's#^[^:]+: last ([0-9]+) motions: ([0-9.]+) mm / ([0-9.]+) rad along them, ([0-9.]+) mm / ([0-9.]+) rad at their ends.*#\2 mm / \3 rad | \4 mm / \5 rad#'; }
verdict() { awk -F'[ /]+' '{ print ($1 <= 3.0 && $3 <= 0.05) ? "yes" : "no" }'; }
{
  echo "# The receding-horizon programme beside the yardstick"
  echo
  echo "\`bash results/paper000-capsule/lp-mpc.sh\`: 10 single-env episodes seeded 0–9 per cell, the last 100 motions; the programme's controller at its defaults (examples/capsule_lp_mpc.rs), the yardstick's (examples/capsule_mpc.rs) on the same seeds."
  echo
  echo "| floor | motion | programme: mean along motions | at their ends | meets 3 mm / 0.05 rad | yardstick: mean along motions | at their ends |"
  echo "|---|---|---|---|---|---|---|"
  for f in glass-box train-0 train-1 train-2 train-3 train-4; do
    for m in rotation translation combined; do
      lp="$("$E/capsule_lp_mpc" "$f" "$m" 10 | tail -1 | cells)"
      ys="$("$E/capsule_mpc" "$f" "$m" 10 | tail -1 | cells)"
      echo "| $f | $m | $lp | $(echo "$lp" | verdict) | $ys |"
    done
  done
} >"$OUT/table.md"
echo "wrote $OUT/table.md"
cat "$OUT/table.md"
