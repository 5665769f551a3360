#!/usr/bin/env bash
# Issue 33 part 2: `--policy lp-mpc`, the receding-horizon controller on the tracking bound's
# linear programme (src/control/capsule_lp_mpc.rs), over every floor and motion type of the
# yardstick's table, with the same eval command and episodes as yardstick.sh, beside `--policy
# mpc`'s figures from yardstick/cells.csv.
#
#   bash results/paper000-capsule/lp-mpc.sh [EPISODES]      (default 10, as yardstick.sh)
#
# Writes results/paper000-capsule/lp-mpc/{table.md,cells.csv}; the eval folders go to
# runs/paper000-capsule/lp-mpc. About 15 min on the 2-core VM (4–5 s per 60 s episode).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
EPISODES="${1:-10}"
bash scripts/setup.sh
export VIRTUAL_ENV="$ROOT/.venv" PATH="$ROOT/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1 OMP_NUM_THREADS=1
cargo build --release --quiet
B="$ROOT/target/release/ferrogym"
RUNS="runs/paper000-capsule/lp-mpc"
OUT="results/paper000-capsule/lp-mpc"
mkdir -p "$RUNS" "$OUT"
for floor in glass-box train-0 train-1 train-2 train-3 train-4; do
  for motion in rotation translation combined; do
    cell="$floor-$motion-lp-mpc"
    "$B" eval capsule-track-v1 --policy lp-mpc --episodes "$EPISODES" --num-envs 2 --threads 1 \
      --set stomach="$floor" --set motion="$motion" --out "$RUNS/$cell" >"$RUNS/$cell.log" 2>&1
    echo "$cell done"
  done
done
python3 - "$RUNS" "$OUT" "$EPISODES" <<'PY'
import csv, json, pathlib, sys
runs, out, episodes = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
mpc = {(r["floor"], r["motion"]): r for r in csv.DictReader(open(out.parent / "yardstick" / "cells.csv")) if r["policy"] == "mpc"}
rows = ["floor,motion,policy,translational_error_mm,orientational_error_rad,end_translational_error_mm,end_orientational_error_rad,criterion_met"]
md = [f"# `--policy lp-mpc` beside `--policy mpc`", "",
      f"`bash results/paper000-capsule/lp-mpc.sh`: `ferrogym eval capsule-track-v1 --policy lp-mpc --episodes {episodes} --num-envs 2`"
      " per cell (the eval command and episodes of yardstick.sh), the last 100 motions; `mpc` from yardstick/cells.csv.", "",
      "| floor | motion | lp-mpc: mean along motions | at their ends | meets 3 mm / 0.05 rad | mpc: mean along motions | closer in position | closer on the axis |",
      "|---|---|---|---|---|---|---|---|"]
for floor in ["glass-box"] + [f"train-{k}" for k in range(5)]:
    for motion in ["rotation", "translation", "combined"]:
        m = json.loads((runs / f"{floor}-{motion}-lp-mpc" / "eval.json").read_text())["scenarios"][0]["metrics"]
        y = mpc[(floor, motion)]
        rows.append(f"{floor},{motion},lp-mpc,{m['translational_error_mm']:.3f},{m['orientational_error_rad']:.4f},"
                    f"{m['end_translational_error_mm']:.3f},{m['end_orientational_error_rad']:.4f},{m['criterion_met']}")
        yt, yo = float(y["translational_error_mm"]), float(y["orientational_error_rad"])
        md.append(f"| {floor} | {motion} | {m['translational_error_mm']:.2f} mm / {m['orientational_error_rad']:.3f} rad | "
                  f"{m['end_translational_error_mm']:.2f} mm / {m['end_orientational_error_rad']:.3f} rad | "
                  f"{'yes' if m['criterion_met'] else 'no'} | {yt:.2f} mm / {yo:.3f} rad | "
                  f"{'lp-mpc' if m['translational_error_mm'] < yt else 'mpc'} | {'lp-mpc' if m['orientational_error_rad'] < yo else 'mpc'} |")
(out / "cells.csv").write_text("\n".join(rows) + "\n")
(out / "table.md").write_text("\n".join(md) + "\n")
print("\n".join(md))
PY
