#!/usr/bin/env bash
# Issue 33 part 2: `--policy mpc` on capsule-track-v1 with `desired_tilt = "floor"` (the desired
# axis takes the floor's tilt at the desired position and heading) beside v1's default "start"
# (yardstick/cells.csv), on the five training stomachs, with yardstick.sh's eval command and
# episodes. The glass box is flat, so the two read the same there.
#
#   bash results/paper000-capsule/desired-tilt.sh [EPISODES]      (default 10)
#
# Writes results/paper000-capsule/desired-tilt/{table.md,cells.csv}; the eval folders go to
# runs/paper000-capsule/desired-tilt. About 8 min on the 2-core VM.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
EPISODES="${1:-10}"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
RUNS="runs/paper000-capsule/desired-tilt"
OUT="results/paper000-capsule/desired-tilt"
mkdir -p "$RUNS" "$OUT"
for floor in train-0 train-1 train-2 train-3 train-4; do
  for motion in rotation translation combined; do
    cell="$floor-$motion-mpc-floor"
    "$B" eval capsule-track-v1 --policy mpc --episodes "$EPISODES" --num-envs 2 --threads 1 \
      --set stomach="$floor" --set motion="$motion" --set desired_tilt=floor --out "$RUNS/$cell" >"$RUNS/$cell.log" 2>&1
    echo "$cell done"
  done
done
python3 - "$RUNS" "$OUT" "$EPISODES" <<'PY'
import csv, json, pathlib, sys
runs, out, episodes = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
start = {(r["floor"], r["motion"]): r for r in csv.DictReader(open(out.parent / "yardstick" / "cells.csv")) if r["policy"] == "mpc"}
rows = ["floor,motion,policy,desired_tilt,translational_error_mm,orientational_error_rad,end_translational_error_mm,end_orientational_error_rad,criterion_met"]
md = ["# `--policy mpc` with the desired axis on the floor's tilt", "",
      f"`bash results/paper000-capsule/desired-tilt.sh`: `ferrogym eval capsule-track-v1 --policy mpc --episodes {episodes} --num-envs 2 --set desired_tilt=floor` per cell,"
      " the last 100 motions, mean along each; \"start\" (v1's default) from yardstick/cells.csv.", "",
      "| floor | motion | desired tilt \"floor\" | meets 3 mm / 0.05 rad | \"start\" (v1's default) |",
      "|---|---|---|---|---|"]
for floor in [f"train-{k}" for k in range(5)]:
    for motion in ["rotation", "translation", "combined"]:
        m = json.loads((runs / f"{floor}-{motion}-mpc-floor" / "eval.json").read_text())["scenarios"][0]["metrics"]
        y = start[(floor, motion)]
        rows.append(f"{floor},{motion},mpc,floor,{m['translational_error_mm']:.3f},{m['orientational_error_rad']:.4f},"
                    f"{m['end_translational_error_mm']:.3f},{m['end_orientational_error_rad']:.4f},{m['criterion_met']}")
        md.append(f"| {floor} | {motion} | {m['translational_error_mm']:.2f} mm / {m['orientational_error_rad']:.3f} rad | "
                  f"{'yes' if m['criterion_met'] else 'no'} | "
                  f"{float(y['translational_error_mm']):.2f} mm / {float(y['orientational_error_rad']):.3f} rad |")
(out / "cells.csv").write_text("\n".join(rows) + "\n")
(out / "table.md").write_text("\n".join(md) + "\n")
print("\n".join(md))
PY
