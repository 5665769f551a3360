#!/usr/bin/env bash
# Issue 33 part 2: capsule-track-v1's model-predictive yardstick (`--policy mpc`) beside the
# coils off (`--policy zero`), per motion type, in the glass box and on the five training
# stomachs, over each cell's last 100 motions (the paper's criterion: ≤ 3.0 mm and ≤ 0.05 rad,
# the means along the motions).
#
#   bash results/paper000-capsule/yardstick.sh [EPISODES]      (default 10: ≥ 100 motions)
#
# Writes results/paper000-capsule/yardstick/{table.md,cells.csv}; the eval folders go to
# runs/paper000-capsule/yardstick. About 10 min on the 2-core VM (the controller simulates two
# extra steps per control step on its copy of the physics).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
EPISODES="${1:-10}"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
RUNS="runs/paper000-capsule/yardstick"
OUT="results/paper000-capsule/yardstick"
mkdir -p "$RUNS" "$OUT"
for floor in glass-box train-0 train-1 train-2 train-3 train-4; do
  for motion in rotation translation combined; do
    for policy in mpc zero; do
      cell="$floor-$motion-$policy"
      "$B" eval capsule-track-v1 --policy "$policy" --episodes "$EPISODES" --num-envs 2 --threads 1 \
        --set stomach="$floor" --set motion="$motion" --out "$RUNS/$cell" >"$RUNS/$cell.log" 2>&1
      echo "$cell done"
    done
  done
done
python3 - "$RUNS" "$OUT" <<'PY'
import json, pathlib, sys
runs, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
rows = []
for floor in ["glass-box"] + [f"train-{k}" for k in range(5)]:
    for motion in ["rotation", "translation", "combined"]:
        cell = {}
        for policy in ["mpc", "zero"]:
            m = json.loads((runs / f"{floor}-{motion}-{policy}" / "eval.json").read_text())["scenarios"][0]["metrics"]
            cell[policy] = m
        rows.append((floor, motion, cell))
csv = ["floor,motion,policy,translational_error_mm,orientational_error_rad,end_translational_error_mm,end_orientational_error_rad,criterion_met"]
md = ["| floor | motion | mpc: mean along motions | mpc: at their ends | meets 3 mm / 0.05 rad | coils off: mean along motions |",
      "|---|---|---|---|---|---|"]
for floor, motion, cell in rows:
    for policy, m in cell.items():
        csv.append(f"{floor},{motion},{policy},{m['translational_error_mm']:.3f},{m['orientational_error_rad']:.4f},"
                   f"{m['end_translational_error_mm']:.3f},{m['end_orientational_error_rad']:.4f},{m['criterion_met']}")
    a, z = cell["mpc"], cell["zero"]
    md.append(f"| {floor} | {motion} | {a['translational_error_mm']:.2f} mm / {a['orientational_error_rad']:.3f} rad | "
              f"{a['end_translational_error_mm']:.2f} mm / {a['end_orientational_error_rad']:.3f} rad | "
              f"{'yes' if a['criterion_met'] else 'no'} | {z['translational_error_mm']:.2f} mm / {z['orientational_error_rad']:.3f} rad |")
(out / "cells.csv").write_text("\n".join(csv) + "\n")
(out / "table.md").write_text("\n".join(md) + "\n")
print("\n".join(md))
PY
